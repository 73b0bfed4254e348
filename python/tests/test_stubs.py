"""The type stubs `_core.pyi` agree with the compiled module: every public function, class
constructor and method of `lcorom._core` has a stub with the same parameter names and
defaults as `inspect.signature` reports, and every stub exists in the module."""

import ast
import inspect
import pathlib

import pytest

import lcorom
from lcorom import _core

STUBS = pathlib.Path(lcorom.__file__).with_name("_core.pyi")


def _params(fn: ast.FunctionDef, drop_self: bool):
    a = fn.args
    args = a.posonlyargs + a.args
    defaults = [inspect.Parameter.empty] * (len(args) - len(a.defaults)) + [
        ast.literal_eval(d) for d in a.defaults
    ]
    out = list(zip([x.arg for x in args], defaults))
    if a.vararg is not None:
        out.append((a.vararg.arg, inspect.Parameter.empty))
    out += [
        (x.arg, inspect.Parameter.empty if d is None else ast.literal_eval(d))
        for x, d in zip(a.kwonlyargs, a.kw_defaults)
    ]
    if a.kwarg is not None:
        out.append((a.kwarg.arg, inspect.Parameter.empty))
    if drop_self and out and out[0][0] == "self":
        out = out[1:]
    return out


def _is_property(fn: ast.FunctionDef) -> bool:
    return any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list)


def _stubs():
    tree = ast.parse(STUBS.read_text())
    funcs, classes = {}, {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            funcs[node.name] = _params(node, False)
        elif isinstance(node, ast.ClassDef):
            methods = {}
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not _is_property(item):
                    methods[item.name] = _params(item, True)
            classes[node.name] = methods
    return funcs, classes


FUNCS, CLASSES = _stubs()


def _runtime(obj, drop_self: bool):
    sig = inspect.signature(obj)
    out = [(p.name, p.default) for p in sig.parameters.values()]
    if drop_self and out and out[0][0] == "self":
        out = out[1:]
    return out


def _public_methods(cls):
    for name, attr in vars(cls).items():
        if name.startswith("_") or inspect.isdatadescriptor(attr):
            continue
        if callable(attr) or isinstance(attr, staticmethod):
            yield name


def _runtime_items():
    items = []
    for name in dir(_core):
        if name.startswith("_"):
            continue
        obj = getattr(_core, name)
        if inspect.isclass(obj):
            if issubclass(obj, BaseException):
                continue
            items.append((name, None))
            items.extend((name, m) for m in _public_methods(obj))
        elif callable(obj):
            items.append((None, name))
    return items


@pytest.mark.parametrize("cls, name", _runtime_items())
def test_signature_matches_stub(cls, name):
    if cls is None:
        assert name in FUNCS, f"no stub for function {name}"
        assert _runtime(getattr(_core, name), False) == FUNCS[name]
        return
    assert cls in CLASSES, f"no stub for class {cls}"
    obj = getattr(_core, cls)
    if name is None:
        # The constructor: the class's signature against the stub's __init__ (inherited
        # from the nearest stubbed base when the class defines none).
        init = next(
            (CLASSES[b.__name__]["__init__"] for b in obj.__mro__
             if b.__name__ in CLASSES and "__init__" in CLASSES[b.__name__]),
            None,
        )
        try:
            sig = _runtime(obj, True)
        except (ValueError, TypeError):
            assert init is None, f"{cls} has a stubbed __init__ but no runtime signature"
            return
        if init is None:
            # Not constructible from Python (no #[new]): nothing to stub.
            assert sig == [], f"no stubbed __init__ for {cls}{sig}"
            return
        assert sig == init, f"{cls}: {sig} != {init}"
        return
    assert name in CLASSES[cls], f"no stub for {cls}.{name}"
    got = _runtime(getattr(obj, name), True)
    assert got == CLASSES[cls][name], f"{cls}.{name}: {got} != {CLASSES[cls][name]}"


def test_every_stub_exists_at_runtime():
    for name in FUNCS:
        assert callable(getattr(_core, name, None)), name
    for cls, methods in CLASSES.items():
        obj = getattr(_core, cls, None)
        assert inspect.isclass(obj), cls
        for m in methods:
            if m.startswith("__"):
                continue
            assert m in vars(obj), f"{cls}.{m} is stubbed but not defined"


def test_no_default_is_rendered_as_ellipsis():
    for cls, name in _runtime_items():
        obj = getattr(_core, cls or name)
        if cls is not None and name is not None:
            obj = getattr(obj, name)
        try:
            sig = inspect.signature(obj)
        except (ValueError, TypeError):
            continue
        for p in sig.parameters.values():
            assert p.default is not Ellipsis, f"{cls}.{name}: {p.name}"


def test_help_of_aerofoil_documents_every_parameter_with_its_symbol():
    doc = lcorom.Aerofoil.__doc__
    for name, symbol in [
        ("omega_bar", "ω̄"),
        ("mu", "μ"),
        ("a_h", "a_h"),
        ("x_alpha", "x_α"),
        ("r_alpha", "r_α"),
        ("zeta_xi", "ζ_ξ"),
        ("zeta_alpha", "ζ_α"),
        ("beta3", "β₃"),
        ("beta5", "β₅"),
        ("pitch_damping", "derived"),
    ]:
        assert f"\n{name} : " in doc and symbol in doc.split(f"\n{name} : ")[1][:200], name
