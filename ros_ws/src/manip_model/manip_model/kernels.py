"""The arm model made callable from compiled (numba) code, for the kernels of the paths that
run model steps per sample: the plant's step (manip_plant.plant), the predictor's walk
(ftc_controller.predictor) and the certified observer (fault_observer.certified_step) are
compiled from the functions registered here, and key their caches on SOURCE_KEY.
rk4_step_jit and rk4_hold_jit are the arm's step alone, compiled: the tests' handle on the
compiled arithmetic, and for scripts.

Nothing here is a copy of an equation: eq. (1) (manip_model.arm.forward_dynamics_scalar and
the terms it calls) and the RK4 step (manip_model.integrators.rk4_arm_step_scalar) are the
plain functions, made callable from compiled code by numba's register_jitable and compiled
into the kernels below; params is TwoLinkArm.params as a float64 array (`arm_params`).

Compiled on first use and cached on disk (numba cache=True). numba keys a cached kernel on
the file that defines it only; the kernels here (and the other packages' kernels built on
these functions) also carry a hash of arm.py and integrators.py (a closure constant, part of
numba's cache key), so an edit there recompiles them instead of loading stale code.
"""
from __future__ import annotations

import hashlib
import inspect
import sys
import types
from pathlib import Path

import numpy as np
from numba import njit
from numba.core.dispatcher import Dispatcher
from numba.extending import register_jitable

from . import arm as _arm
from . import integrators as _integrators
from .arm import forward_dynamics_scalar
from .integrators import rk4_arm_hold_scalar, rk4_arm_step_scalar

#: the plain functions the kernels are compiled from, callees first
SOURCE_FUNCTIONS = (_arm.mass_terms, _arm.coriolis_coefficient, _arm.gravity_terms,
                    _arm.friction_terms, _arm.mass_solve_scalar, forward_dynamics_scalar,
                    rk4_arm_step_scalar, rk4_arm_hold_scalar)
for _f in SOURCE_FUNCTIONS:
    register_jitable(_f)


def module_key(*modules) -> int:
    """A hash of the modules' source (63 bits, a numba int64 constant)."""
    digest = hashlib.sha256()
    for module in modules:
        digest.update(inspect.getsource(module).encode())
    return int.from_bytes(digest.digest()[:8], 'little') >> 1


def source_key(*modules) -> int:
    """SOURCE_KEY combined with a hash of `modules`: the key of a kernel that also compiles
    registered functions of those modules (numba keys a cached kernel on its own file only)."""
    return SOURCE_KEY ^ module_key(*modules) if modules else SOURCE_KEY


def rebound(fn, key: int | None = None, **names):
    """A copy of the plain function `fn` (a kernel's Python function, `dispatcher.py_func`,
    or a registered one) that calls `names` (global name -> function) instead of its own
    globals of those names: the same kernel over another callee, e.g. a plugin's compiled
    torque in place of the paper's laws. numba resolves a compiled function's callees
    through its globals, but keys its cache on the code and the closure only, so a copy
    that holds a closure constant `key` must be given a key of its own (its own modules'
    source_key combined with callee_key of each callee): two kernels over different callees
    never share a cache entry."""
    missing = sorted(set(names) - set(fn.__code__.co_names))
    if missing:
        raise ValueError(f'{fn.__qualname__} does not call {missing}')
    if fn.__code__.co_freevars not in ((), ('key',)):
        raise ValueError(f'{fn.__qualname__} closes over {fn.__code__.co_freevars}, '
                         "not over a cache key alone ('key')")
    closure = fn.__closure__
    if fn.__code__.co_freevars:
        if key is None:
            raise ValueError(f'{fn.__qualname__} is keyed: give the copy a key of its own')
        closure = (types.CellType(key),)
    copy = types.FunctionType(fn.__code__, {**fn.__globals__, **names}, fn.__name__,
                              fn.__defaults__, closure)
    # a name of its own: numba names a compiled function (and the environment a cached one
    # is loaded with) by its qualified name and a per-process number, so a copy under the
    # original's name could be linked to the original's code or environment
    callees = repr(sorted((n, getattr(f, '__module__', ''), getattr(f, '__qualname__', ''))
                          for n, f in names.items()))
    tag = hashlib.sha256(f'{key}{callees}'.encode()).hexdigest()[:16]
    copy.__qualname__ = f'{fn.__qualname__}_over_{tag}'
    copy.__name__ = f'{fn.__name__}_over_{tag}'
    copy.__module__ = fn.__module__
    copy.__doc__, copy.__kwdefaults__ = fn.__doc__, fn.__kwdefaults__
    return copy


def callee_key(fn) -> int:
    """The cache key a kernel that calls `fn` (a plugin's function, plain or a numba
    dispatcher) must add to its own: the source of every module of fn's top-level package
    (or of its module alone), with fn's module and qualified name, so that an edit anywhere in
    that package, or another function, is another kernel. Raises ValueError saying why fn
    cannot be keyed: a lambda, a closure or a function defined inside another (their code
    and captured values are not in any source numba could key on), or no source file."""
    py = getattr(fn, 'py_func', fn)
    name = getattr(py, '__qualname__', repr(py))
    if not isinstance(py, types.FunctionType):
        raise ValueError(f'{name} is not a function')
    if py.__name__ == '<lambda>' or '<locals>' in py.__qualname__ or py.__code__.co_freevars:
        raise ValueError(f'{name} is a lambda, a closure or defined inside a function: '
                         'give it a def of its own at module level')
    module = inspect.getmodule(py)
    path = getattr(module, '__file__', None)
    if module is None or not path:
        raise ValueError(f'{name} has no source file to key the cache on (defined in '
                         '__main__ or interactively?): put it in a module')
    top = sys.modules.get(module.__name__.split('.')[0])
    roots = [Path(p) for p in getattr(top, '__path__', [])]
    files = sorted({f for r in roots for f in r.rglob('*.py')
                    if not f.name.startswith('.') and f.is_file()}) or [Path(path)]
    digest = hashlib.sha256(f'{module.__name__}:{py.__qualname__}'.encode())
    try:
        for f in files:
            digest.update(f'{f.relative_to(f.anchor)}\0'.encode())
            digest.update(f.read_bytes())
    except OSError as exc:
        raise ValueError(f'{name}: cannot read its package source ({exc})') from None
    return int.from_bytes(digest.digest()[:8], 'little') >> 1


def rebuilt(kernel, key: int, **names):
    """The compiled kernel (a numba dispatcher) rebuilt with its options over other callees
    (`rebound`), keyed `key`, cached on disk."""
    options = {k: v for k, v in kernel.targetoptions.items() if k != 'nopython'}
    return njit(cache=True, **options)(rebound(kernel.py_func, key, **names))


def registered(fn):
    """fn callable from compiled code: a numba dispatcher as it is, a plain function
    registered (register_jitable) once."""
    if isinstance(fn, Dispatcher) or fn in _REGISTERED:
        return fn
    _REGISTERED.add(register_jitable(fn))
    return fn


_REGISTERED: set = set()


def _source_key() -> int:
    """A hash of the modules that define SOURCE_FUNCTIONS."""
    return module_key(_arm, _integrators)


#: eq. (1) and the RK4 step compiled as they are (not cached: the tests' handle on them)
accel_jit = njit(fastmath=False)(forward_dynamics_scalar)
rk4_scalar_jit = njit(fastmath=False)(rk4_arm_step_scalar)


def _build(source_key: int):
    """The cached kernels; `source_key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False)
    def rk4_step_jit(p, x, tau0, tau_mid, tau1, h):
        """One RK4 step with stage torques (as rk4_arm_step); returns a new (4,) array."""
        source_key  # noqa: B018  (keys the cache on the equations' source)
        r = rk4_arm_step_scalar(p, x[0], x[1], x[2], x[3], tau0[0], tau0[1],
                                tau_mid[0], tau_mid[1], tau1[0], tau1[1], h)
        out = np.empty(4)
        out[0], out[1], out[2], out[3] = r
        return out

    @njit(cache=True, fastmath=False)
    def rk4_hold_jit(p, x, tau, h, n):
        """n RK4 steps of size h under the constant torque tau; returns a new (4,) array."""
        source_key  # noqa: B018  (keys the cache on the equations' source)
        x0, x1, x2, x3 = rk4_arm_hold_scalar(p, x[0], x[1], x[2], x[3], tau[0], tau[1], h, n)
        out = np.empty(4)
        out[0], out[1], out[2], out[3] = x0, x1, x2, x3
        return out

    return rk4_step_jit, rk4_hold_jit


SOURCE_KEY = _source_key()
rk4_step_jit, rk4_hold_jit = _build(SOURCE_KEY)


def arm_params(arm) -> np.ndarray:
    """The params array of the kernels for a TwoLinkArm."""
    return np.array(arm.params, dtype=float)
