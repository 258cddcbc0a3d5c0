"""The INS error-state vector: which state is where, by name.

The core is the 15-state vector of Groves (2015) eq. 67 (book sec. 14.2.4, the
local-navigation-frame implementation)::

    x = ( delta_psi_nb_n,  delta_v_eb_n,  (delta L_b, delta lambda_b, delta h_b),  b_a,  b_g )
          0:3 att          3:6 vel         6:9 pos                                  9:12  12:15

Sign conventions (Groves book sec. 14.2.1 and the tutorial, sec. V)
-------------------------------------------------------------------
Every error is *estimate minus truth*:

- ``delta_v_eb_n = v~_eb_n - v_eb_n`` [m/s], NED;
- ``delta L_b = L~_b - L_b``, ``delta lambda_b = lambda~_b - lambda_b`` [rad] and
  ``delta h_b = h~_b - h_b`` [m] (curvilinear position, *not* metres north/east/down; the
  NED metres are ``delta L (R_N + h)``, ``delta lambda (R_E + h) cos L`` and ``-delta h``);
- the attitude error ``delta_psi_nb_n`` [rad] is the small rotation, resolved in NED, that
  takes the true attitude onto the estimate::

      C~_b_n = (I + [delta_psi_nb_n x]) C_b_n,   i.e.   C~_b_n C_n_b ~= I + [delta_psi_nb_n x]

  so it is corrected by ``C_b_n = (I - [delta_psi_nb_n x]) C~_b_n`` (closed-loop feedback);
- ``b_a`` [m/s^2] and ``b_g`` [rad/s] are the (residual) accelerometer and gyro biases left
  in the IMU outputs that the INS integrates, resolved in the body frame (FRD):
  ``f~_ib_b - f_ib_b = b_a + noise``, ``omega~_ib_b - omega_ib_b = b_g + noise``.

Optional states are appended after the core 15, in a fixed order, so that the core slices
never move (book sec. 14.2): accelerometer and gyro scale factors ``s_a``, ``s_g``
(3 each, the diagonal of M_a, M_g of the error model eqs. 3-4), accelerometer and gyro
cross-coupling (misalignment) ``m_a``, ``m_g`` (6 each, off-diagonal of M, in the order
xy, xz, yx, yz, zx, zy, so that ``delta f_x = m_xy f_y + m_xz f_z`` ...), the GNSS antenna
lever arm ``l_ba_b`` [m] (body frame) and mounting (boresight) angles ``mount`` [rad].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

__all__ = ["StateLayout", "CORE_BLOCKS", "OPTIONAL_BLOCKS", "INS15", "CROSS_COUPLING_INDEX",
           "cross_pattern"]

#: (name, size, labels) of the 15 core states of Groves eq. 67, in order.
CORE_BLOCKS: tuple[tuple[str, int, tuple[str, ...]], ...] = (
    ("att", 3, ("att_n", "att_e", "att_d")),
    ("vel", 3, ("vel_n", "vel_e", "vel_d")),
    ("pos", 3, ("lat", "lon", "hgt")),
    ("b_a", 3, ("ba_x", "ba_y", "ba_z")),
    ("b_g", 3, ("bg_x", "bg_y", "bg_z")),
)

_CROSS = ("xy", "xz", "yx", "yz", "zx", "zy")
#: (row, column) in M of each cross-coupling state, in the order of _CROSS
CROSS_COUPLING_INDEX = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


def cross_pattern(u):
    """(3, 6) matrix D(u) with ``D(u) m = M(m) u`` for the off-diagonal M of the states m."""
    import numpy as np

    D = np.zeros((3, 6))
    for k, (i, j) in enumerate(CROSS_COUPLING_INDEX):
        D[i, k] = u[j]
    return D

#: option keyword -> (name, size, labels) of the optional blocks, in their fixed order.
OPTIONAL_BLOCKS: dict[str, tuple[str, int, tuple[str, ...]]] = {
    "accel_scale": ("s_a", 3, ("sa_x", "sa_y", "sa_z")),
    "gyro_scale": ("s_g", 3, ("sg_x", "sg_y", "sg_z")),
    "accel_cross_coupling": ("m_a", 6, tuple(f"ma_{c}" for c in _CROSS)),
    "gyro_cross_coupling": ("m_g", 6, tuple(f"mg_{c}" for c in _CROSS)),
    "lever_arm": ("l_ba_b", 3, ("lever_x", "lever_y", "lever_z")),
    "mounting": ("mount", 3, ("mount_x", "mount_y", "mount_z")),
    "sideslip": ("slip", 1, ("slip_k",)),
    "g_sensitivity": ("G_g", 9, tuple(f"gg_{r}{c}" for r in "xyz" for c in "xyz")),
    "odometer_scale": ("odo_k", 1, ("odo_k",)),
    "suspension_pitch": ("dive", 1, ("dive_k",)),
}


@dataclass(frozen=True)
class StateLayout:
    """Positions of the named blocks of an error-state vector.

    Build it with :meth:`from_options`; the core 15 states always come first (see the
    module docstring for the meaning and sign of every state).

    Attributes
    ----------
    blocks : tuple of (str, int)
        Block names and sizes, in order.
    slices : Mapping[str, slice]
        Block name -> slice into the state vector (read-only).
    size : int
        Number of states.
    labels : tuple of str
        One short label per state ("att_n", "vel_e", "lat", "ba_x", ...), for column names.
    """

    blocks: tuple[tuple[str, int], ...]
    slices: Mapping[str, slice] = field(init=False, repr=False, compare=False)
    size: int = field(init=False, compare=False)
    labels: tuple[str, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        known = {name: (size, labels) for name, size, labels in CORE_BLOCKS}
        known.update({name: (size, labels) for name, size, labels in OPTIONAL_BLOCKS.values()})
        order = [b[0] for b in CORE_BLOCKS] + [b[0] for b in OPTIONAL_BLOCKS.values()]
        blocks = tuple((str(n), int(s)) for n, s in self.blocks)
        names = [n for n, _ in blocks]
        if names[:len(CORE_BLOCKS)] != [b[0] for b in CORE_BLOCKS]:
            raise ValueError(f"the layout must start with the core blocks "
                             f"{[b[0] for b in CORE_BLOCKS]}, got {names}")
        if len(set(names)) != len(names):
            raise ValueError(f"repeated block in {names}")
        for name, size in blocks:
            if name not in known:
                raise ValueError(f"unknown state block {name!r}; known: {order}")
            if size != known[name][0]:
                raise ValueError(f"block {name!r} has {known[name][0]} states, not {size}")
        positions = [order.index(n) for n in names]
        if positions != sorted(positions):
            raise ValueError(f"blocks must appear in the order {order}, got {names}")
        slices = {}
        labels: list[str] = []
        start = 0
        for name, size in blocks:
            slices[name] = slice(start, start + size)
            labels.extend(known[name][1])
            start += size
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "slices", MappingProxyType(slices))
        object.__setattr__(self, "size", start)
        object.__setattr__(self, "labels", tuple(labels))

    @classmethod
    def from_options(cls, *, accel_scale: bool = False, gyro_scale: bool = False,
                     accel_cross_coupling: bool = False, gyro_cross_coupling: bool = False,
                     lever_arm: bool = False, mounting: bool = False,
                     sideslip: bool = False, g_sensitivity: bool = False,
                     odometer_scale: bool = False,
                     suspension_pitch: bool = False) -> "StateLayout":
        """The core 15 states of Groves eq. 67 plus the optional blocks that are switched on.

        Parameters
        ----------
        accel_scale, gyro_scale : bool
            Scale-factor errors ``s_a``, ``s_g`` (3 each) [-].
        accel_cross_coupling, gyro_cross_coupling : bool
            Cross-coupling errors ``m_a``, ``m_g`` (6 each) [-].
        lever_arm : bool
            GNSS antenna lever-arm error ``l_ba_b`` (3) [m], body frame.
        mounting : bool
            Mounting (boresight) angle errors ``mount`` (3) [rad].
        g_sensitivity : bool
            Gyro g-dependent bias matrix G_g (9, row-major) [rad/s per m/s^2] of eq. 4.
        sideslip : bool
            Tyre sideslip coefficient ``slip`` (1) [rad per m/s^2]: a land vehicle's lateral
            velocity in a turn, ``v_y = -k v_x a_lat`` with ``a_lat = v_x omega_z``.
        odometer_scale : bool
            Odometer scale-factor error ``odo_k`` (1) [-]: the wheel odometry measures
            ``(1 + k)`` times the speed of the vehicle reference point.
        suspension_pitch : bool
            Suspension pitch coefficient ``dive`` (1) [rad per m/s^2]: a land vehicle's body
            pitches by ``k a_x`` on its suspension under longitudinal acceleration, so the
            vertical NHC becomes ``v_z = k v_x a_x``
            (:func:`insproc.estimation.measurements.suspension_pitch_regressor`).

        Returns
        -------
        StateLayout
        """
        flags = {"accel_scale": accel_scale, "gyro_scale": gyro_scale,
                 "accel_cross_coupling": accel_cross_coupling,
                 "gyro_cross_coupling": gyro_cross_coupling,
                 "lever_arm": lever_arm, "mounting": mounting, "sideslip": sideslip,
                 "g_sensitivity": g_sensitivity, "odometer_scale": odometer_scale,
                 "suspension_pitch": suspension_pitch}
        blocks = [(name, size) for name, size, _ in CORE_BLOCKS]
        blocks += [OPTIONAL_BLOCKS[k][:2] for k in OPTIONAL_BLOCKS if flags[k]]
        return cls(tuple(blocks))

    def with_block(self, option: str) -> "StateLayout":
        """This layout with one more optional block (an option keyword of
        :meth:`from_options`, e.g. ``"odometer_scale"``); itself when it has it already."""
        name, size, _ = OPTIONAL_BLOCKS[option]
        if name in self.slices:
            return self
        return StateLayout(tuple(self.blocks) + ((name, size),))

    def __contains__(self, name: object) -> bool:
        return name in self.slices

    def __len__(self) -> int:
        return self.size

    def index(self, label: str) -> int:
        """Position of the state with this label ("vel_e" -> 4)."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise KeyError(f"no state labelled {label!r}; labels are {list(self.labels)}") \
                from None


#: The 15-state layout of Groves eq. 67.
INS15 = StateLayout.from_options()
