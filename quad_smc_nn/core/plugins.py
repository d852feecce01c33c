"""
Controllers and trajectories from other packages, by Python entry point (docs/plugins.md).

A package registers a controller in its packaging metadata, in the entry-point group
``quad_smc_nn.controllers``: ``NAME = package.module:OBJECT``, where OBJECT is a
:class:`quad_smc_nn.core.cascade.Registered` (its class, label and meaning); a
trajectory in ``quad_smc_nn.trajectories``: ``NAME = package.module:CLASS``, a
:class:`quad_smc_nn.core.trajectories.Trajectory` subclass. This package registers its
own (smc, smc_nn, pid, ismc_adaptive; circle, spiral, lemniscate, hover) the same way,
in setup.py.
:func:`load` reads the group once: a name two packages claim, an entry point that does
not load or whose object breaks the contract is left out, with one line that names it,
its package and the cause; the others are registered as if it were not there. A name
this package registers stays its own: another package's claim of it is left out.
"""

import importlib.metadata
import re
from typing import Callable, Dict, List, Mapping, Optional, Tuple

CONTROLLERS_GROUP = 'quad_smc_nn.controllers'
OWN = 'quad-smc-nn'  # this package's distribution name (normalized)
ORIGINS: Dict[Tuple[str, str], str] = {}  # (group, name) -> the package it is registered by


def origin(group: str, name: str) -> str:
    """Return the package that registers ``name`` in ``group`` (this package if unknown)."""
    return ORIGINS.get((group, name), OWN)


def normalized(name: str) -> str:
    """Return a distribution name as the packaging standards compare them."""
    return re.sub(r'[-_.]+', '-', name).lower()


def first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f'{type(error).__name__}: {text[0]}' if text else type(error).__name__


def load(group: str, check: Callable[[str, object], Optional[str]],
         own: Mapping[str, object], what: str = 'controller'
         ) -> Tuple[Dict[str, object], Dict[str, str]]:
    """
    Return (name -> object, name -> the one-line reason it is left out) of ``group``.

    A name this package and another claim stays this package's (its defaults depend on
    it); the other's claim is left out under the key ``NAME (PACKAGE)``. A name two
    other packages claim is used by neither.

    ``check(name, object)`` returns what breaks the contract, or None. ``own``: this
    package's objects by name, used when its own metadata is not there (a source tree
    on sys.path, not installed); installed, its entry points are the way in, as for
    any other package.
    """
    claims: Dict[str, List[Tuple[str, importlib.metadata.EntryPoint]]] = {}
    for entry in importlib.metadata.entry_points(group=group):
        package = normalized(entry.dist.name) if entry.dist is not None else '(unknown)'
        seen = claims.setdefault(entry.name, [])
        if all((package, entry.value) != (p, e.value) for p, e in seen):
            seen.append((package, entry))
    if not any(p == OWN for seen in claims.values() for p, _ in seen):
        for name in own:  # not installed: this package's own, as its entry points say
            claims.setdefault(name, []).insert(0, (OWN, None))
    registry: Dict[str, object] = {}
    problems: Dict[str, str] = {}
    order = list(own)  # this package's first, in its order; then the others by name
    for name, seen in sorted(claims.items(), key=lambda c: (
            c[0] not in own, order.index(c[0]) if c[0] in own else 0, c[0])):
        packages = sorted({p for p, _ in seen})
        if len(packages) > 1 and OWN in packages:  # this package's names stay its own
            others = [p for p in packages if p != OWN]
            problems[f'{name} ({", ".join(others)})'] = (
                f'{what} {name!r} is claimed by {" and ".join(packages)}: {OWN}\'s is used, '
                f'{" and ".join(others)}\'s is left out (rename it)')
            seen = [(p, e) for p, e in seen if p == OWN]
        elif len(packages) > 1:
            problems[name] = (f'{what} {name!r} is claimed by {" and ".join(packages)}: '
                              'neither is used (uninstall one of them)')
            continue
        package, entry = seen[0]
        where = f'{what} {name!r} (package {package}' + (
            f', {entry.value})' if entry is not None else ')')
        try:
            found = own[name] if entry is None else entry.load()
        except Exception as error:  # noqa: B902 - any failure of a plugin's import is its own
            problems[name] = f'{where} cannot be loaded: {first_line(error)}'
            continue
        broken = check(name, found)
        if broken:
            problems[name] = f'{where}: {broken}'
            continue
        registry[name] = found
        ORIGINS[group, name] = package
    return registry, problems
