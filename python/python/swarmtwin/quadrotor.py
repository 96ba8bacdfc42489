"""The rigid-body quadrotor (Rust crate ``quadrotor``): presets, and one vehicle flown open loop (rotor speeds) or
closed loop (a trajectory through the cascaded controller).

Frames: world ENU (x east, y north, z up, metres); body FLU; quaternions ``[x, y, z, w]`` rotating body into world;
body rates in rad/s; rotor speeds in rad/s, in the preset's rotor order.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import _native

__all__ = ["Trajectory", "closed_loop", "hover_state", "open_loop", "preset"]


@dataclass
class Trajectory:
    """States after each command period: ``p``, ``v`` (n, 3), ``q`` (n, 4, xyzw), ``w`` (n, 3), ``rotors`` (n, 4)."""

    p: npt.NDArray[np.float64]
    v: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    w: npt.NDArray[np.float64]
    rotors: npt.NDArray[np.float64]


def preset(name: str = "airsim_generic") -> dict:
    """``{"params": ..., "gains": ...}`` of a preset (``airsim_generic`` or ``crazyflie``); every value in SI units."""
    return json.loads(_native.quadrotor_preset(name))


def hover_state(params: dict, position=(0.0, 0.0, 0.0), yaw: float = 0.0) -> tuple:
    """At rest in the air at ``position`` with heading ``yaw`` (rad, from east), rotors at the hover speed."""
    om = float(np.sqrt(params["mass"] * 9.81 / (4.0 * params["k_eta"])))
    q = (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))
    return (tuple(map(float, position)), (0.0, 0.0, 0.0), q, (0.0, 0.0, 0.0), (om, om, om, om))


def _trajectory(states: list) -> Trajectory:
    cols = list(zip(*states))
    return Trajectory(*(np.asarray(c, dtype=np.float64) for c in cols))


def open_loop(
    params: dict, initial: tuple, commands: npt.ArrayLike, dt_cmd: float, dt_physics: float = 0.001
) -> Trajectory:
    """Rotor-speed commands (n, 4), each held ``dt_cmd`` seconds of RK4 steps of ``dt_physics``."""
    cmds = [tuple(map(float, c)) for c in np.asarray(commands, dtype=np.float64)]
    return _trajectory(_native.quadrotor_open_loop(json.dumps(params), initial, cmds, dt_cmd, dt_physics))


def closed_loop(
    params: dict,
    gains: dict,
    initial: tuple,
    positions: npt.ArrayLike,
    velocities: npt.ArrayLike,
    accelerations: npt.ArrayLike,
    yaws: npt.ArrayLike,
    dt_cmd: float,
    dt_physics: float = 0.001,
) -> Trajectory:
    """Trajectory points through the cascaded controller: positions (n, 3), velocity and acceleration feed-forwards
    (n, 3), yaws (n,)."""
    vec = lambda a: tuple(map(float, a))  # noqa: E731
    pts = [
        (vec(p), vec(v), vec(a), float(y))
        for p, v, a, y in zip(np.asarray(positions), np.asarray(velocities), np.asarray(accelerations), np.asarray(yaws))
    ]
    return _trajectory(
        _native.quadrotor_closed_loop(json.dumps(params), json.dumps(gains), initial, pts, dt_cmd, dt_physics)
    )
