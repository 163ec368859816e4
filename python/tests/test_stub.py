"""The type stub ``empowered/_core.pyi`` tells the truth about the run-time module.

Both ways: every class, function, method, static method and property the stub declares
exists in ``empowered._core`` with the same kind, on the same class, with the same bases
and the same parameters (names, kinds, defaults); and every public name of the module and
of each of its classes is declared in the stub. The stub in the source tree is checked,
since that is the file that is edited; the installed package carries a copy of it.
"""

import ast
import inspect
from pathlib import Path

import pytest

import empowered._core as core

STUB = Path(__file__).resolve().parents[1] / "empowered" / "_core.pyi"
TREE = ast.parse(STUB.read_text(encoding="utf-8"), filename=str(STUB))

# Module-level statements of the stub that name no run-time object: imports and the type
# aliases / TypeVars (plain assignments) the annotations use.
ALIASES = {
    t.id
    for node in TREE.body
    if isinstance(node, ast.Assign)
    for t in node.targets
    if isinstance(t, ast.Name)
}

STUB_CLASSES = {n.name: n for n in TREE.body if isinstance(n, ast.ClassDef)}
STUB_FUNCTIONS = {n.name: n for n in TREE.body if isinstance(n, ast.FunctionDef)}
STUB_VALUES = {
    n.target.id: n
    for n in TREE.body
    if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
}
RUNTIME_CLASSES = sorted(
    name for name, obj in vars(core).items() if inspect.isclass(obj) and obj.__module__ == core.__name__
)


def is_public(name):
    return not name.startswith("_")


def stub_member_kind(node):
    """'property', 'staticmethod', 'constructor' or 'method' for a def in a class body."""
    decorators = {d.id for d in node.decorator_list if isinstance(d, ast.Name)}
    if "property" in decorators:
        return "property"
    if "staticmethod" in decorators:
        return "staticmethod"
    return "constructor" if node.name == "__init__" else "method"


def runtime_member_kind(cls, name):
    """The kind of `name` defined on `cls` itself (not inherited), or None."""
    if name == "__init__":
        # A pyo3 class is constructible exactly when it has a #[new], whose signature
        # Python sees as the class's text signature.
        return "constructor" if cls.__text_signature__ is not None else None
    if name not in vars(cls):
        return None
    attr = vars(cls)[name]
    if isinstance(attr, staticmethod):
        return "staticmethod"
    if inspect.isdatadescriptor(attr):
        return "property"
    return "method" if callable(attr) else "value"


def stub_members(cls_node):
    return {n.name: n for n in cls_node.body if isinstance(n, ast.FunctionDef)}


def stub_parameters(fn, drop_first):
    """(name, kind, default) of a stub def's parameters; default is `...` when the stub's
    default is not a literal, `inspect.Parameter.empty` when there is none."""
    a = fn.args
    positional = [(p, inspect.Parameter.POSITIONAL_ONLY) for p in a.posonlyargs]
    positional += [(p, inspect.Parameter.POSITIONAL_OR_KEYWORD) for p in a.args]
    defaults = [inspect.Parameter.empty] * (len(positional) - len(a.defaults)) + list(a.defaults)
    out = [(p.arg, kind, d) for (p, kind), d in zip(positional, defaults)]
    if a.vararg:
        out.append((a.vararg.arg, inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.empty))
    for p, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((p.arg, inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.empty if d is None else d))
    if a.kwarg:
        out.append((a.kwarg.arg, inspect.Parameter.VAR_KEYWORD, inspect.Parameter.empty))

    def literal(d):
        if d is inspect.Parameter.empty:
            return d
        try:
            return ast.literal_eval(d)
        except ValueError:
            return ...

    out = [(n, k, literal(d)) for n, k, d in out]
    return out[1:] if drop_first else out


def runtime_parameters(obj, drop_first):
    params = list(inspect.signature(obj).parameters.values())
    out = [(p.name, p.kind, p.default) for p in params]
    return out[1:] if drop_first else out


def assert_same_parameters(where, stub_params, runtime_params):
    assert [(n, k) for n, k, _ in stub_params] == [(n, k) for n, k, _ in runtime_params], (
        f"{where}: the stub's parameters {stub_params} differ from the run time's {runtime_params}"
    )
    for (name, _, sd), (_, _, rd) in zip(stub_params, runtime_params):
        if sd is not ...:
            assert sd == rd, f"{where}({name}=...): stub default {sd!r}, run-time default {rd!r}"


def test_the_stub_names_no_alias_the_module_defines():
    assert ALIASES.isdisjoint(vars(core)), ALIASES & set(vars(core))


def test_module_names_agree():
    runtime_public = {n for n in vars(core) if is_public(n)}
    declared = set(STUB_CLASSES) | set(STUB_FUNCTIONS) | set(STUB_VALUES)
    assert runtime_public <= declared, f"not in the stub: {sorted(runtime_public - declared)}"
    assert declared <= set(vars(core)), f"not at run time: {sorted(declared - set(vars(core)))}"
    for name in STUB_CLASSES:
        assert inspect.isclass(getattr(core, name)), f"{name} is a class in the stub only"
    for name, fn in STUB_FUNCTIONS.items():
        obj = getattr(core, name)
        assert callable(obj) and not inspect.isclass(obj), f"{name} is a function in the stub only"
        assert_same_parameters(name, stub_parameters(fn, False), runtime_parameters(obj, False))
    for name, node in STUB_VALUES.items():
        expected = {"str": str, "int": int, "float": float, "bool": bool}[ast.unparse(node.annotation)]
        assert isinstance(getattr(core, name), expected), name


def test_every_runtime_class_is_in_the_stub():
    assert set(RUNTIME_CLASSES) == set(STUB_CLASSES)


@pytest.mark.parametrize("name", RUNTIME_CLASSES)
def test_class_agrees_with_the_stub(name):
    cls, node = getattr(core, name), STUB_CLASSES[name]
    stub_bases = [ast.unparse(b) for b in node.bases]
    runtime_bases = [b.__name__ for b in cls.__bases__ if b is not object]
    assert stub_bases == runtime_bases, f"{name}: stub bases {stub_bases}, run time {runtime_bases}"

    members = stub_members(node)
    runtime_public = {n for n in vars(cls) if is_public(n)}
    assert runtime_public <= set(members), (
        f"{name} defines {sorted(runtime_public - set(members))}, which its stub class does not declare"
    )
    if "__init__" not in members:
        assert runtime_member_kind(cls, "__init__") is None, f"{name} is constructible at run time"
    for member, fn in members.items():
        kind = stub_member_kind(fn)
        assert runtime_member_kind(cls, member) == kind, (
            f"{name}.{member}: a {kind} in the stub, "
            f"{runtime_member_kind(cls, member)} on the run-time class itself"
        )
        where = f"{name}.{member}"
        if kind == "constructor":
            assert_same_parameters(where, stub_parameters(fn, True), runtime_parameters(cls, False))
        elif kind == "method":
            assert_same_parameters(where, stub_parameters(fn, True), runtime_parameters(getattr(cls, member), True))
        elif kind == "staticmethod":
            assert_same_parameters(where, stub_parameters(fn, False), runtime_parameters(getattr(cls, member), False))


def test_base_classes_are_not_constructible():
    for base in (core.SearchAlgorithm, core.ContextualSearchAlgorithm, core.Task):
        with pytest.raises(TypeError):
            base()
