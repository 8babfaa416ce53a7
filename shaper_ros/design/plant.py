"""
Linear mass-spring-damper plants with uncertain spring and damper parameters.

The plant is ``M xddot + C(theta) xdot + K(theta) x = D u`` with ``n`` masses
and a single force input ``u`` (N).  Stiffness and damping are affine in the
named parameters,

    K(theta) = K_0 + sum_p theta_p dK_p,   C(theta) = C_0 + sum_p theta_p dC_p,

so that a chain spring ``k1`` is a parameter whose value is its stiffness
(N/m) and whose pattern ``dK`` is the unit stiffness between its two masses.
The state is ``x = [positions (n), velocities (n)]`` (m, m/s).
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import Iterable, Mapping, Sequence, TYPE_CHECKING

import numpy as np
import scipy.linalg

from .errors import SpecError
from .validators import (force_vector, label, link_pattern, number,
                         positive_vector, square)

if TYPE_CHECKING:       # spec.py imports this module
    from .spec import DesignSpec

# Relative size below which an eigenvalue of K counts as a rigid-body mode.
_RIGID_TOL = 1e-9


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class Parameter:
    """
    A named plant parameter that K and C depend on linearly.

    Attributes
    ----------
    name : str
        Parameter name used in specs (``k1``, ``c2``, ``K``).
    nominal : float
        Nominal value (N/m for springs, N s/m for dampers, 1 for scales).
    stiffness : ndarray, shape (n, n)
        dK/dtheta.
    damping : ndarray, shape (n, n)
        dC/dtheta.
    kind : str
        ``spring``, ``damper`` or ``scale``.

    """

    name: str
    nominal: float
    stiffness: np.ndarray
    damping: np.ndarray
    kind: str


@dataclass(frozen=True, eq=False)
class Modes:
    """
    Undamped normal modes of ``K v = omega^2 M v``.

    Attributes
    ----------
    frequencies : ndarray, shape (n,)
        Natural frequencies omega (rad/s), ascending; rigid-body modes are 0.
    shapes : ndarray, shape (n, n)
        Mass-normalized mode shapes as columns, ``V.T M V = I``.
    rigid : ndarray of bool, shape (n,)
        True for rigid-body (zero-frequency) modes.

    """

    frequencies: np.ndarray
    shapes: np.ndarray
    rigid: np.ndarray

    @property
    def flexible(self) -> np.ndarray:
        """Mask of the flexible modes."""
        return ~self.rigid


@dataclass(frozen=True, eq=False)
class Plant:
    """
    A linear mass-spring-damper plant with one force input.

    Build it with :meth:`chain` or :meth:`from_matrices`; do not mutate the
    arrays (they are read-only).

    Attributes
    ----------
    mass : ndarray, shape (n, n)
        Symmetric positive definite mass matrix M (kg).
    forcing : ndarray, shape (n,)
        Force distribution D: the force on each mass per unit input.
    parameters : tuple of Parameter
        The named parameters K and C depend on.
    stiffness_fixed, damping_fixed : ndarray, shape (n, n)
        Parts of K and C that no parameter scales.
    mass_names : tuple of str
        A name per mass (``mass1`` ...), used as joint names.

    """

    mass: np.ndarray
    forcing: np.ndarray
    parameters: tuple[Parameter, ...]
    stiffness_fixed: np.ndarray
    damping_fixed: np.ndarray
    mass_names: tuple[str, ...]

    # -- construction -----------------------------------------------------
    @classmethod
    def chain(cls, masses: Sequence[float],
              springs: Iterable[float | Mapping] = (),
              dampers: Iterable[float | Mapping] = (),
              force_on: int | Sequence[float] = 1) -> 'Plant':
        """
        Build a plant from masses joined by springs and dampers.

        Parameters
        ----------
        masses : sequence of float
            Masses m_i (kg), numbered from 1.
        springs : iterable
            Either numbers (stiffness of the spring between masses i and
            i+1, named ``k1``, ``k2`` ...) or mappings ``{stiffness, between:
            [i, j], name}`` where ``j = 0`` means ground.
        dampers : iterable
            As ``springs`` with ``damping`` (N s/m), named ``c1`` ...
        force_on : int or sequence of float
            1-based index of the mass the force acts on, or the full force
            distribution vector D.

        Returns
        -------
        Plant

        """
        masses = positive_vector('plant.masses', masses)
        n = masses.size
        params = []
        for kind, items, value_key in (('spring', springs, 'stiffness'),
                                       ('damper', dampers, 'damping')):
            prefix = 'k' if kind == 'spring' else 'c'
            section = 'plant.springs' if kind == 'spring' else 'plant.dampers'
            items = list(items or [])
            for idx, item in enumerate(items):
                key = f'{section}[{idx}]'
                if isinstance(item, Mapping):
                    unknown = set(item) - {value_key, 'between', 'name'}
                    if unknown:
                        raise SpecError(f'{key}', f'keys among {value_key}, '
                                        'between, name', sorted(unknown))
                    value = number(f'{key}.{value_key}', item.get(value_key),
                                   minimum=0.0)
                    between = item.get('between', [idx + 1, idx + 2])
                    name = label(f'{key}.name',
                                 item.get('name', f'{prefix}{idx + 1}'))
                else:
                    value = number(key, item, minimum=0.0)
                    between = [idx + 1, idx + 2]
                    name = f'{prefix}{idx + 1}'
                pattern = link_pattern(f'{key}.between', between, n)
                zero = np.zeros((n, n))
                params.append(Parameter(
                    name=name, nominal=value,
                    stiffness=_frozen(pattern if kind == 'spring' else zero),
                    damping=_frozen(pattern if kind == 'damper' else zero),
                    kind=kind))
        names = [p.name for p in params]
        dup = sorted({x for x in names if names.count(x) > 1})
        if dup:
            raise SpecError('plant', 'unique spring and damper names',
                            dup)
        return cls(mass=_frozen(np.diag(masses)),
                   forcing=_frozen(force_vector('plant.force_on', force_on, n)),
                   parameters=tuple(params),
                   stiffness_fixed=_frozen(np.zeros((n, n))),
                   damping_fixed=_frozen(np.zeros((n, n))),
                   mass_names=tuple(f'mass{i + 1}' for i in range(n)))

    @classmethod
    def from_matrices(cls, M, K, C=None, D=None) -> 'Plant':
        """
        Build a plant from full matrices.

        Parameters
        ----------
        M, K : array_like, shape (n, n)
            Mass (kg) and stiffness (N/m) matrices, both symmetric.
        C : array_like, shape (n, n), optional
            Damping matrix (N s/m); zero if omitted.
        D : array_like, shape (n,), optional
            Force distribution; force on mass 1 if omitted.

        Returns
        -------
        Plant
            With parameters ``K`` (and ``C`` when given): scale factors on the
            whole matrix, nominal 1.

        """
        M = square('plant.M', M)
        n = M.shape[0]
        K = square('plant.K', K, n)
        C = np.zeros((n, n)) if C is None else square('plant.C', C, n)
        if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12 * np.abs(M).max()):
            raise SpecError('plant.M', 'a symmetric matrix', M)
        if np.linalg.eigvalsh(M).min() <= 0:
            raise SpecError('plant.M', 'a positive definite matrix', M)
        scale = max(np.abs(K).max(), 1e-300)
        if not np.allclose(K, K.T, rtol=1e-12, atol=1e-12 * scale):
            raise SpecError('plant.K', 'a symmetric matrix', K)
        if np.linalg.eigvalsh(K).min() < -1e-9 * scale:
            raise SpecError('plant.K', 'a positive semidefinite matrix', K)
        D = np.eye(n)[0] if D is None else force_vector('plant.D', D, n)
        zero = np.zeros((n, n))
        params = [Parameter('K', 1.0, _frozen(K), _frozen(zero), 'scale')]
        if np.any(C):
            params.append(Parameter('C', 1.0, _frozen(zero), _frozen(C),
                                    'scale'))
        return cls(mass=_frozen(M), forcing=_frozen(D),
                   parameters=tuple(params),
                   stiffness_fixed=_frozen(zero),
                   damping_fixed=_frozen(zero),
                   mass_names=tuple(f'mass{i + 1}' for i in range(n)))

    # -- basic properties ---------------------------------------------------
    @property
    def n(self) -> int:
        """Return the number of masses (degrees of freedom)."""
        return self.mass.shape[0]

    @property
    def state_dim(self) -> int:
        """Return the number of states, 2 n."""
        return 2 * self.n

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the parameters, in order."""
        return tuple(p.name for p in self.parameters)

    def parameter(self, name: str) -> Parameter:
        """Return the parameter called ``name``; SpecError if unknown."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise SpecError('parameter', f'one of {list(self.parameter_names)}',
                        name)

    def values(self, overrides: Mapping[str, float] | None = None
               ) -> dict[str, float]:
        """Return all parameter values, nominal unless overridden."""
        values = {p.name: p.nominal for p in self.parameters}
        for name, value in (overrides or {}).items():
            self.parameter(name)
            values[name] = float(value)
        return values

    def with_values(self, overrides: Mapping[str, float]) -> 'Plant':
        """Return a copy whose nominal values are ``overrides``."""
        values = self.values(overrides)
        params = tuple(Parameter(p.name, values[p.name], p.stiffness,
                                 p.damping, p.kind) for p in self.parameters)
        return Plant(self.mass, self.forcing, params, self.stiffness_fixed,
                     self.damping_fixed, self.mass_names)

    # -- matrices -------------------------------------------------------
    def matrices(self, overrides: Mapping[str, float] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return (M, C, K) at the given parameter values.

        Returns
        -------
        M, C, K : ndarray, shape (n, n)

        """
        values = self.values(overrides)
        K = self.stiffness_fixed.copy()
        C = self.damping_fixed.copy()
        for p in self.parameters:
            K += values[p.name] * p.stiffness
            C += values[p.name] * p.damping
        return self.mass, C, K

    def state_space(self, overrides: Mapping[str, float] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the continuous-time state space ``xdot = A x + B u``.

        Returns
        -------
        A : ndarray, shape (2n, 2n)
        B : ndarray, shape (2n,)

        """
        M, C, K = self.matrices(overrides)
        n = self.n
        Minv = np.linalg.inv(M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ K
        A[n:, n:] = -Minv @ C
        B = np.concatenate([np.zeros(n), Minv @ self.forcing])
        return A, B

    def state_space_derivative(
            self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """
        Return (dA/dp, dB/dp) for parameter ``name`` (Eq. 15).

        K and C are affine in the parameters, so the derivative does not
        depend on where it is taken; M and D do not depend on them, so
        dB/dp is zero.

        Returns
        -------
        dA : ndarray, shape (2n, 2n)
        dB : ndarray, shape (2n,)

        """
        p = self.parameter(name)
        n = self.n
        Minv = np.linalg.inv(self.mass)
        dA = np.zeros((2 * n, 2 * n))
        dA[n:, :n] = -Minv @ p.stiffness
        dA[n:, n:] = -Minv @ p.damping
        return dA, np.zeros(2 * n)

    def modes(self, overrides: Mapping[str, float] | None = None) -> Modes:
        """Compute the undamped, mass-normalized normal modes; cached."""
        return _modes(self, tuple(sorted(self.values(overrides).items())))

    def energy(self, state: np.ndarray, target: np.ndarray,
               overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """
        Residual energy about a rest position (Eq. 34).

        ``E = 1/2 v^T M v + 1/2 (q - q_f)^T K (q - q_f)`` (J).

        Parameters
        ----------
        state : ndarray, shape (..., 2n)
            States [positions, velocities].
        target : ndarray, shape (n,)
            Rest position q_f (m).
        overrides : mapping, optional
            Parameter values (nominal when omitted).

        Returns
        -------
        ndarray, shape (...)

        """
        M, _, K = self.matrices(overrides)
        n = self.n
        dq = state[..., :n] - target
        v = state[..., n:]
        return 0.5 * (np.einsum('...i,ij,...j->...', v, M, v)
                      + np.einsum('...i,ij,...j->...', dq, K, dq))

    def is_rest(self, position: np.ndarray) -> bool:
        """
        Return whether ``position`` is a rest position for every parameter.

        That is an equilibrium under zero force: K_0 q = 0 and dK_p q = 0
        for all p.
        """
        q = np.asarray(position, float)
        scale = max(1.0, float(np.abs(q).max()))
        mats = [self.stiffness_fixed] + [p.stiffness for p in self.parameters]
        for K in mats:
            if np.abs(K @ q).max(initial=0.0) > 1e-9 * scale * max(
                    1.0, np.abs(K).max(initial=0.0)):
                return False
        return True

    def rigid_body_time(self, displacement: np.ndarray,
                        input_limit: float) -> float:
        """
        Return the bang-bang time of the rigid-body part of a move (s).

        ``2 sqrt(|eta_f| / (|b| u_max))`` per rigid mode, with ``eta_f``
        the modal displacement and ``b`` the modal input gain: a lower
        bound on the final time of the move.

        Parameters
        ----------
        displacement : ndarray, shape (n,)
            End minus start positions of the move (m).
        input_limit : float
            Force limit u_max (N).

        Returns
        -------
        float
            The longest of these times; 1 s when no rigid mode moves.

        """
        modes = self.modes()
        V = modes.shapes
        eta_f = V.T @ self.mass @ displacement
        b = V.T @ self.forcing
        times = [2.0 * math.sqrt(abs(eta_f[i]) / (abs(b[i]) * input_limit))
                 for i in np.nonzero(modes.rigid)[0]
                 if abs(b[i]) > 1e-12 and abs(eta_f[i]) > 0]
        return max(times) if times else 1.0

    def describe(self) -> dict:
        """Return a plain-data description (for reports)."""
        M, C, K = self.matrices()
        return {'masses': self.n,
                'M': M.tolist(), 'K': K.tolist(), 'C': C.tolist(),
                'D': self.forcing.tolist(),
                'parameters': {p.name: p.nominal for p in self.parameters}}


@functools.lru_cache(maxsize=64)
def _modes(plant: Plant, values: tuple) -> Modes:
    # the designs ask for the same plant's modes at every trial final time
    M, _, K = plant.matrices(dict(values))
    lam, V = scipy.linalg.eigh(K, M)
    scale = max(abs(lam).max(), 1e-300)
    rigid = lam <= _RIGID_TOL * scale
    lam = np.where(rigid, 0.0, lam)
    rigid = np.array(rigid, dtype=bool)
    rigid.flags.writeable = False
    return Modes(frequencies=_frozen(np.sqrt(lam)), shapes=_frozen(V),
                 rigid=rigid)


def rigid_body_time(spec: DesignSpec) -> float:
    """
    Return :meth:`Plant.rigid_body_time` of the spec's move (s).

    A lower bound on the final time, and the first guess of its search.
    """
    return spec.plant.rigid_body_time(spec.move.end - spec.move.start,
                                      spec.input_limit)
