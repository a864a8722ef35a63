"""The sources a run's code is made of, found by the code, and the digest that keys stored runs by them.

A stored run is reused only for exactly the settings and the code that made it. The code is found,
never listed by hand: ``package_sources`` walks a package's folders (every module of ``plant`` and
``controllers`` is part of every key), ``module_closure`` follows a module's imports, statically,
through the modules of a user's own (a controller of the user's and every module of the user's it
imports, outside the installed packages and the standard library).

``code_digest`` hashes what the code does, not how it is written down: each module's syntax tree
without its docstrings (comments are not in the tree), with its module name. Editing a docstring or a
comment keeps every key; changing an expression, a constant or a message changes them all.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import sys
import sysconfig
from functools import lru_cache
from pathlib import Path


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


@lru_cache(maxsize=2048)
def _normalised(path: str, mtime_ns: int, size: int) -> str:
    """The syntax tree of the file without docstrings, as text (cached per file version)."""
    return _normalise(Path(path).read_bytes(), path)


def _normalise(source: bytes, path: str) -> str:
    try:
        tree = ast.parse(source, filename=path)
    except SyntaxError:  # not Python we can read: its bytes count as they are
        return hashlib.sha256(source).hexdigest()
    return ast.dump(_strip_docstrings(tree), annotate_fields=False, include_attributes=False)


def normalised_source(path, *, cached: bool = True) -> str:
    """``path``'s code as ``code_digest`` hashes it: its syntax tree without docstrings; ``cached``: reuse
    the tree of the file's last version seen (by its time stamp and size; the package's own sources), else
    read it now (a user's module, which may change within one time stamp)."""
    if not cached:
        return _normalise(Path(path).read_bytes(), str(path))
    st = Path(path).stat()
    return _normalised(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)


def code_digest(sources: dict, *, cached: bool = True) -> str:
    """The SHA-256 (hex) of ``sources`` ({module name: file path}) as ``normalised_source`` reads them."""
    h = hashlib.sha256()
    for name in sorted(sources):
        h.update(name.encode() + b"\0" + normalised_source(sources[name], cached=cached).encode() + b"\0")
    return h.hexdigest()


def package_sources(package: str) -> dict:
    """{module name: path} of every module of the installed or importable ``package`` (its folders walked)."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise ValueError(f"{package!r} is not an importable package")
    out = {}
    for folder in spec.submodule_search_locations:
        root = Path(folder)
        for p in sorted(root.rglob("*.py")):
            parts = p.relative_to(root).with_suffix("").parts
            if any(part.startswith(".") for part in parts):
                continue
            name = ".".join((package, *parts[:-1])) if parts[-1] == "__init__" else ".".join((package, *parts))
            out[name] = p
    return out


def _installed_roots() -> tuple:
    paths = sysconfig.get_paths()
    roots = {paths[k] for k in ("stdlib", "platstdlib", "purelib", "platlib") if k in paths}
    roots |= {p for p in sys.path if "site-packages" in p or "dist-packages" in p}
    return tuple(str(Path(r).resolve()) for r in roots if r)


def is_installed(path) -> bool:
    """Whether ``path`` belongs to the standard library or an installed package (not a user's own module)."""
    p = str(Path(path).resolve())
    return any(p == r or p.startswith(r.rstrip("/") + "/") for r in _installed_roots())


def _imports(path: Path, module: str, is_package: bool) -> set:
    """The absolute module names ``path`` (module ``module``) imports, statically: ``import a.b`` gives
    a.b and a; ``from .x import y`` gives the resolved package.x and package.x.y (y may be a module)."""
    try:
        tree = ast.parse(path.read_bytes(), filename=str(path))
    except SyntaxError:
        return set()
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                found |= {".".join(parts[:i]) for i in range(1, len(parts) + 1)}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target:
                found.add(target)
                found |= {f"{target}.{a.name}" for a in node.names if a.name != "*"}
    return found


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` but those under ``if TYPE_CHECKING:`` (imports for type hints only, which
    never run)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
                todo.extend(child.orelse)
                continue
            todo.append(child)


def module_closure(module: str, accept) -> dict:
    """{module name: path} of ``module`` and of every module it imports, transitively, for which
    ``accept(name, path)`` holds (the walk does not go through a module that is not accepted). Modules
    that cannot be found (a name imported from a module, not a module) are skipped."""
    out, todo, refused = {}, [module], set()
    while todo:
        name = todo.pop()
        if name in out or name in refused:
            continue
        top = name.partition(".")[0]
        if top != name and top in refused:  # an installed package's submodules are not looked up (imported)
            continue
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError, AttributeError):
            continue
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            continue
        path = Path(spec.origin)
        if not accept(name, path):
            refused.add(name)
            continue
        out[name] = path
        todo.extend(_imports(path, name, spec.submodule_search_locations is not None) - set(out))
    return out


__all__ = ["code_digest", "normalised_source", "package_sources", "module_closure", "is_installed"]
