"""EXP3.S picks a skill per rally from the library that ``empowered reproduce opponent``
wrote, against the opponent who best-responds to where the returns land.

    empowered reproduce opponent --out results/opponent
    python examples/opponent_selector.py results/opponent/skills.json --rallies 500

Prints the selector's win rate, that of a uniform pick over the same library on the same
rallies' noise, and how often the selector played each skill in the second half.
"""

from __future__ import annotations

import argparse

import numpy as np

import empowered as em


def play(library: em.SkillLibrary, rallies: int, seed: int, selector: em.Exp3S | None):
    """Win rate of `selector` (or of a uniform pick when None) and the skills it played."""
    match = em.tasks.TableTennisMatch(opponent="best_response", seed=seed)
    rng = np.random.default_rng(seed)
    picks = []
    won_total = 0
    for rally in range(rallies):
        i = selector.ask() if selector is not None else int(rng.integers(len(library)))
        # θ of rally r from the library's stream (seed + r, skill, 0).
        theta = library.sample(i, 1, seed=seed + rally)
        won, _, _ = match.play(theta)
        if selector is not None:
            selector.tell(i, float(won[0]))
        won_total += int(won[0])
        picks.append(i)
    return won_total / rallies, picks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("skills", help="the skills.json of `empowered reproduce opponent`")
    parser.add_argument("--rallies", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    library = em.SkillLibrary.load(args.skills)
    print(f"{len(library)} skills: " + ", ".join(s.name for s in library.skills))
    # Switches of the best skill at the reproduction's rate: 10 per 2,000 rallies.
    selector = em.Exp3S(len(library), horizon=args.rallies, switches=max(1, args.rallies // 200),
                        seed=args.seed)
    rate, picks = play(library, args.rallies, args.seed, selector)
    uniform, _ = play(library, args.rallies, args.seed, None)
    print(f"EXP3.S:  {100 * rate:5.1f} % of {args.rallies} points won (γ = {selector.gamma:.2f})")
    print(f"uniform: {100 * uniform:5.1f} %")
    late = np.bincount(picks[len(picks) // 2:], minlength=len(library)) / (len(picks) - len(picks) // 2)
    for skill, share in zip(library.skills, late):
        print(f"  {skill.name:>12}: played {100 * share:5.1f} % of the second half")


if __name__ == "__main__":
    main()
