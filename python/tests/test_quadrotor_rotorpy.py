"""The rigid-body quadrotor against RotorPy's `Multirotor` (PyPI `rotorpy` 3.0.0, its dynamics with aero on): the
same vehicle parameters and the same rotor-speed commands, no controller, 2 s of flight. Position within 1 cm and
attitude within 0.5 deg, on four manoeuvres, for both presets. Closed loop, each project flies a position step and a
figure-8 with its own controller; the figures are printed (the README quotes them) and checked for sanity only."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarmtwin import quadrotor

# RotorPy is installed by `make package` (see pyproject.toml).
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.multirotor import Multirotor

DT_CMD = 0.01
STEPS = 200  # 2 s
PRESETS = ["airsim_generic", "crazyflie"]


def rotorpy_params(p: dict) -> dict:
    """Our parameters in RotorPy's `quad_params` form (same frames: world z up, body z along the thrust)."""
    i = p["inertia"]
    return {
        "mass": p["mass"],
        "Ixx": i[0][0], "Iyy": i[1][1], "Izz": i[2][2],
        "Ixy": i[0][1], "Ixz": i[0][2], "Iyz": i[1][2],
        "c_Dx": p["drag_quadratic"][0], "c_Dy": p["drag_quadratic"][1], "c_Dz": p["drag_quadratic"][2],
        "num_rotors": 4,
        "rotor_pos": {f"r{k + 1}": np.asarray(r, dtype=float) for k, r in enumerate(p["rotor_positions"])},
        "rotor_directions": np.asarray(p["rotor_directions"], dtype=float),
        "rI": np.zeros(3),
        "k_eta": p["k_eta"], "k_m": p["k_m"], "k_d": p["k_d"], "k_z": p["k_z"], "k_h": p["k_h"],
        "k_flap": p["k_flap"],
        "tau_m": p["tau_m"],
        "rotor_speed_min": p["rotor_speed_min"], "rotor_speed_max": p["rotor_speed_max"],
        "motor_noise_std": 0.0,
        "kp_att": 310.0, "kd_att": 57.0,
    }


def rotorpy_vehicle(p: dict, initial: tuple) -> tuple[Multirotor, dict]:
    pos, vel, q, w, rot = initial
    state = {
        "x": np.array(pos), "v": np.array(vel), "q": np.array(q), "w": np.array(w),
        "wind": np.zeros(3), "rotor_speeds": np.array(rot),
    }
    # A tight tolerance: the reference's own integration error stays far below the tolerances checked.
    v = Multirotor(rotorpy_params(p), initial_state=state, control_abstraction="cmd_motor_speeds", aero=True,
                   integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})
    return v, state


def manoeuvre(name: str, p: dict) -> np.ndarray:
    """Rotor-speed commands (STEPS, 4) in the preset's rotor order."""
    om = np.sqrt(p["mass"] * 9.81 / (4 * p["k_eta"]))
    pos = np.asarray(p["rotor_positions"])
    dirs = np.asarray(p["rotor_directions"])
    cmds = np.full((STEPS, 4), om)
    if name == "thrust_step":
        cmds *= 1.1
    elif name == "roll_rate_step":
        # 0.2 s of more thrust on the left-hand rotors (FLU y > 0), then equal: a step in the roll rate.
        cmds[:20] *= np.where(pos[:, 1] > 0, 1.005, 0.995)
    elif name == "yaw_torque":
        # Rotors with a positive reaction torque faster, the others slower: a yaw torque at about the same thrust.
        cmds *= np.where(dirs > 0, 1.02, 0.98)
    return cmds


def angle_deg(q1: np.ndarray, q2: np.ndarray) -> float:
    from scipy.spatial.transform import Rotation

    return float(np.degrees((Rotation.from_quat(q1).inv() * Rotation.from_quat(q2)).magnitude()))


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("name", ["hover", "thrust_step", "roll_rate_step", "yaw_torque"])
def test_open_loop_matches_rotorpy(preset: str, name: str) -> None:
    p = quadrotor.preset(preset)["params"]
    initial = quadrotor.hover_state(p, position=(0.0, 0.0, 10.0), yaw=0.3)
    cmds = manoeuvre(name, p)
    ours = quadrotor.open_loop(p, initial, cmds, DT_CMD)
    vehicle, state = rotorpy_vehicle(p, initial)
    for c in cmds:
        state = vehicle.step(state, {"cmd_motor_speeds": c}, DT_CMD)
    moved = float(np.linalg.norm(ours.p[-1] - np.array(initial[0])))
    dp = float(np.linalg.norm(ours.p[-1] - state["x"]))
    da = angle_deg(ours.q[-1], state["q"])
    print(f"{preset} {name}: moved {moved:.3f} m, |dp| {dp:.2e} m, attitude {da:.2e} deg")
    assert dp < 0.01, (dp, ours.p[-1], state["x"])
    assert da < 0.5, (da, ours.q[-1], state["q"])
    # Each manoeuvre does what it says.
    if name == "hover":
        assert moved < 1e-9
    if name == "thrust_step":
        assert ours.p[-1][2] > initial[0][2] + 1.0, ours.p[-1]
    if name == "roll_rate_step":
        assert abs(ours.w[-1][0]) > 0.05, ours.w[-1]
    if name == "yaw_torque":
        assert abs(ours.w[-1][2]) > 0.05, ours.w[-1]


def figure8(t: np.ndarray, a: float = 2.0, period: float = 8.0, z: float = 10.0):
    """A lemniscate of Gerono in the horizontal plane: position, velocity, acceleration at times t."""
    om = 2 * np.pi / period
    pos = np.stack([a * np.sin(om * t), a * np.sin(om * t) * np.cos(om * t), np.full_like(t, z)], axis=1)
    vel = np.stack([a * om * np.cos(om * t), a * om * np.cos(2 * om * t), np.zeros_like(t)], axis=1)
    acc = np.stack([-a * om**2 * np.sin(om * t), -2 * a * om**2 * np.sin(2 * om * t), np.zeros_like(t)], axis=1)
    return pos, vel, acc


def rotorpy_closed_loop(p: dict, initial: tuple, pos, vel, acc) -> np.ndarray:
    vehicle, state = rotorpy_vehicle(p, initial)
    ctrl = SE3Control(rotorpy_params(p))
    out = []
    for k in range(len(pos)):
        flat = {"x": pos[k], "x_dot": vel[k], "x_ddot": acc[k], "x_dddot": np.zeros(3), "x_ddddot": np.zeros(3),
                "yaw": 0.0, "yaw_dot": 0.0}
        u = ctrl.update(k * DT_CMD, state, flat)
        state = vehicle.step(state, u, DT_CMD)
        out.append(state["x"].copy())
    return np.asarray(out)


def closed_loop_figures(preset: str) -> dict:
    pr = quadrotor.preset(preset)
    p, g = pr["params"], pr["gains"]
    initial = quadrotor.hover_state(p, position=(0.0, 0.0, 10.0))
    # A 1 m step in x, 10 s.
    n = 1000
    target = np.tile([1.0, 0.0, 10.0], (n, 1))
    zeros = np.zeros((n, 3))
    ours = quadrotor.closed_loop(p, g, initial, target, zeros, zeros, np.zeros(n), DT_CMD).p[:, 0]
    theirs = rotorpy_closed_loop(p, initial, target, zeros, zeros)[:, 0]
    t = np.arange(1, 3 * 800 + 1) * DT_CMD  # three laps of an 8 s figure-8
    pos, vel, acc = figure8(t)
    start = quadrotor.hover_state(p, position=tuple(figure8(np.zeros(1))[0][0]))
    ours8 = quadrotor.closed_loop(p, g, start, pos, vel, acc, np.zeros(len(t)), DT_CMD).p
    theirs8 = rotorpy_closed_loop(p, start, pos, vel, acc)
    rms = lambda e: float(np.sqrt(np.mean(np.sum(e**2, axis=1))))  # noqa: E731
    return {
        "preset": preset,
        "swarmtwin": {**step_figures(ours), "figure8_rms_m": rms(ours8 - pos)},
        "rotorpy_se3": {**step_figures(theirs), "figure8_rms_m": rms(theirs8 - pos)},
    }


def step_figures(x: np.ndarray) -> dict:
    frac = x / 1.0
    t10 = int(np.argmax(frac >= 0.1))
    t90 = int(np.argmax(frac >= 0.9))
    out = np.nonzero(np.abs(frac - 1.0) > 0.02)[0]
    settle = (out[-1] + 1) * DT_CMD if len(out) else 0.0
    return {"rise_time_s": (t90 - t10) * DT_CMD, "overshoot_pct": float(max(0.0, frac.max() - 1.0) * 100),
            "settling_time_s": float(settle)}


@pytest.mark.parametrize("preset", PRESETS)
def test_closed_loop_side_by_side(preset: str) -> None:
    f = closed_loop_figures(preset)
    print(json.dumps(f))
    for who in ("swarmtwin", "rotorpy_se3"):
        r = f[who]
        assert 0.0 < r["rise_time_s"] < 5.0, f
        assert r["settling_time_s"] < 10.0, f
        assert r["figure8_rms_m"] < 0.5, f
