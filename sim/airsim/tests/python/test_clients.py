"""The stock AirSim Python client against `swarmtwin serve`: the call sequences of hello_drone.py,
multi_agent_drone.py, add_drone.py, path.py and pause_continue_drone.py, frames, images and errors."""

import io
import math
import time

import numpy as np
import pytest

from conftest import CLIENT, airsim


def _pos(p):
    return np.array([p.x_val, p.y_val, p.z_val])


def _euler(q):
    """(pitch, roll, yaw) of a FRD->NED quaternion, ZYX, as airsim.to_eularian_angles (cosysairsim has none)."""
    w, x, y, z = q.w_val, q.x_val, q.y_val, q.z_val
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return pitch, roll, yaw


def test_connect_and_versions(swarm_server):
    c = swarm_server.client()
    assert c.ping()
    assert sorted(c.listVehicles()) == ["Drone1", "Drone2", "Drone3"]
    assert "Drone1" in c.getSettingsString()


def test_three_drones_fly_concurrently_and_frames_agree(swarm_server):
    c = swarm_server.client()
    names = ["Drone1", "Drone2", "Drone3"]
    for n in names:
        c.enableApiControl(True, n)
        assert c.armDisarm(True, n)
    for f in [c.takeoffAsync(vehicle_name=n) for n in names]:
        f.join()
    for n in names:
        assert c.getMultirotorState(vehicle_name=n).landed_state == airsim.LandedState.Flying
    targets = {"Drone1": (6, 10, -5), "Drone2": (-4, 6, -6), "Drone3": (3, -5, -4)}
    futures = [c.moveToPositionAsync(*targets[n], 4, vehicle_name=n) for n in names]
    for f in futures:
        f.join()
    spawn = {"Drone1": (4, 0, 0), "Drone2": (8, 0, 0), "Drone3": (0, 6, 0)}
    for n in names:
        s = c.getMultirotorState(vehicle_name=n)
        local = _pos(s.kinematics_estimated.position)
        assert np.linalg.norm(local - targets[n]) < 0.7, (n, local)
        pose = c.simGetVehiclePose(vehicle_name=n)
        assert np.linalg.norm(_pos(pose.position) - local) < 0.2
        # Global NED = local + the settings' spawn offset.
        g = c.simGetObjectPose(n)
        assert np.linalg.norm(_pos(g.position) - (np.array(targets[n]) + spawn[n])) < 0.7, (n, _pos(g.position))
        assert s.timestamp > 1_600_000_000 * 10**9
        assert isinstance(s.gps_location.latitude, float)
    # Unknown objects: a NaN pose.
    assert math.isnan(c.simGetObjectPose("nothing").position.x_val)


def test_sensors_of_hello_drone(swarm_server):
    c = swarm_server.client()
    imu = c.getImuData(vehicle_name="Drone1")
    assert abs(imu.linear_acceleration.z_val + 9.8) < 0.5
    baro = c.getBarometerData(vehicle_name="Drone1")
    assert baro.pressure > 90_000
    mag = c.getMagnetometerData(vehicle_name="Drone1")
    assert np.linalg.norm(_pos(mag.magnetic_field_body)) > 0.1
    gps = c.getGpsData(vehicle_name="Drone1")
    assert gps.is_valid and abs(gps.gnss.geo_point.latitude - 47.641468) < 0.01


def test_preemption_answers_false_then_true(swarm_server):
    c = swarm_server.client()
    c.enableApiControl(True, "Drone1")
    c.takeoffAsync(vehicle_name="Drone1").join()
    long = c.moveByVelocityAsync(1, 0, 0, 30, vehicle_name="Drone1")
    time.sleep(0.3)
    short = c.moveByVelocityZAsync(0, 1, -3, 1, vehicle_name="Drone1")
    assert long.join() is False or long.result is False
    short.join()
    assert short.result is True
    # A getter on the same connection answers while a motion call is pending.
    pending = c.moveByVelocityAsync(0, 0, -0.5, 3, vehicle_name="Drone1")
    t0 = time.time()
    c.getMultirotorState(vehicle_name="Drone1")
    assert time.time() - t0 < 0.5
    pending.join()


def test_images_decode(swarm_server):
    c = swarm_server.client()
    reqs = [airsim.ImageRequest("0", airsim.ImageType.Scene),
            airsim.ImageRequest("0", airsim.ImageType.Scene, False, False),
            airsim.ImageRequest("front_center", airsim.ImageType.DepthPlanar, True),
            airsim.ImageRequest("1", airsim.ImageType.DepthPerspective, True),
            airsim.ImageRequest("0", airsim.ImageType.Segmentation, False, False),
            airsim.ImageRequest("bottom_center", airsim.ImageType.DepthVis)]
    rs = c.simGetImages(reqs, vehicle_name="Drone3")
    assert len(rs) == 6
    png = rs[0].image_data_uint8
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    raw = np.frombuffer(rs[1].image_data_uint8, np.uint8).reshape(rs[1].height, rs[1].width, 3)
    assert (rs[1].width, rs[1].height) == (128, 72) and raw.std() > 1
    depth = np.array(rs[2].image_data_float, np.float32).reshape(rs[2].height, rs[2].width)
    assert depth.shape == (72, 128)
    # The front camera at ground level sees the ground plane below the horizon.
    assert depth[-5:].max() < 100 and depth[:5].min() > 1000
    persp = np.array(rs[3].image_data_float, np.float32)
    assert len(persp) == 256 * 144
    seg = np.frombuffer(rs[4].image_data_uint8, np.uint8)
    assert len(seg) == 3 * 128 * 72
    assert rs[5].image_data_uint8[:4] == b"\x89PNG"
    # Other drones in view show up in the segmentation: Drone3 teleported to PlayerStart, nose north, sees Drone1
    # resting 4 m ahead (global (4, 0, 0)) and, past it, Drone2 at (8, 0, 0) (yawed, so wider than Drone1).
    c.enableApiControl(True, "Drone3")
    c.simSetVehiclePose(airsim.Pose(airsim.Vector3r(0, -6, 0), airsim.Quaternionr()), True, "Drone3")
    r = c.simGetImages([airsim.ImageRequest("0", airsim.ImageType.Segmentation, False, False)], vehicle_name="Drone3")[0]
    seg = np.frombuffer(r.image_data_uint8, np.uint8).reshape(-1, 3)
    colours = {tuple(p) for p in seg}
    # The site's grey and each drone's own colour.
    assert (128, 128, 128) in colours and len(colours) in (2, 3), colours
    png = c.simGetImage("0", airsim.ImageType.Scene, vehicle_name="Drone3")
    assert png[:4] == b"\x89PNG"


def test_pause_and_continue(swarm_server):
    c = swarm_server.client()
    c.simPause(True)
    assert c.simIsPause()
    t0 = c.getMultirotorState(vehicle_name="Drone1").timestamp
    time.sleep(0.2)
    assert c.getMultirotorState(vehicle_name="Drone1").timestamp == t0
    c.simContinueForTime(0.5)
    t1 = c.getMultirotorState(vehicle_name="Drone1").timestamp
    assert c.simIsPause()
    assert abs((t1 - t0) / 1e9 - 0.5) < 0.02, (t1 - t0) / 1e9
    c.simPause(False)
    assert not c.simIsPause()


def test_add_vehicle_and_reset(swarm_server):
    c = swarm_server.client()
    pose = airsim.Pose(airsim.Vector3r(20, 0, 0), airsim.Quaternionr())
    assert c.simAddVehicle("Drone9", "simpleflight", pose)
    assert "Drone9" in c.listVehicles()
    c.enableApiControl(True, "Drone9")
    c.takeoffAsync(vehicle_name="Drone9").join()
    assert abs(_pos(c.simGetObjectPose("Drone9").position)[0] - 20) < 0.3
    c.reset()
    assert "Drone9" not in c.listVehicles()
    assert not c.isApiControlEnabled("Drone1")


def test_errors_are_rpc_errors_and_the_server_keeps_serving(swarm_server):
    c = swarm_server.client()
    with pytest.raises(Exception) as e:
        c.getMultirotorState(vehicle_name="NoSuchDrone")
    assert "Vehicle API for 'NoSuchDrone' is not available" in str(e.value)
    # Disturbances are in the world but not controllable.
    with pytest.raises(Exception) as e:
        c.enableApiControl(True, "Intruder1")
    assert "disturbance" in str(e.value)
    assert not math.isnan(c.simGetObjectPose("Intruder1").position.x_val)
    with pytest.raises(Exception) as e:
        c.client.call("noSuchMethod", 1, 2)
    assert "could not find function 'noSuchMethod' with argument count 2" in str(e.value)
    with pytest.raises(Exception) as e:
        c.client.call("getMultirotorState")
    assert "invalid number of arguments" in str(e.value)
    with pytest.raises(Exception) as e:
        c.client.call("moveByVelocity", "fast", 0, 0, 1, 0, {"is_rate": True, "yaw_or_rate": 0.0}, "Drone1")
    assert "vx: expected a number, got str" in str(e.value)
    assert c.ping()


def test_path_and_landing(swarm_server):
    c = swarm_server.client()
    c.enableApiControl(True, "Drone2")
    c.takeoffAsync(vehicle_name="Drone2").join()
    assert c.getMultirotorState(vehicle_name="Drone2").landed_state == 1
    c.moveToZAsync(-5, 3, vehicle_name="Drone2").join()
    path = [airsim.Vector3r(5, 0, -5), airsim.Vector3r(5, 5, -5), airsim.Vector3r(0, 5, -5)]
    assert c.moveOnPathAsync(path, 4, 60, airsim.DrivetrainType.ForwardOnly, airsim.YawMode(False, 0), 20, 1,
                             vehicle_name="Drone2").join() is not False
    p = _pos(c.getMultirotorState(vehicle_name="Drone2").kinematics_estimated.position)
    assert np.linalg.norm(p - (0, 5, -5)) < 0.7, p
    c.rotateToYawAsync(45, vehicle_name="Drone2").join()
    c.landAsync(vehicle_name="Drone2").join()
    s = c.getMultirotorState(vehicle_name="Drone2")
    assert s.landed_state == 0 and abs(s.kinematics_estimated.position.z_val) < 0.1


def test_collision_with_a_site_wall(server_factory, tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    # A wall 10 m north of PlayerStart (scene ENU: y = 10), 10 m wide, 8 m high, plus the ground.
    (site / "collision.obj").write_text(
        "v -5 10 0\nv 5 10 0\nv 5 10 8\nv -5 10 8\nv -5 10.5 0\nv 5 10.5 0\nv 5 10.5 8\nv -5 10.5 8\n"
        "f 1 2 3 4\nf 5 6 7 8\nf 1 5 8 4\nf 2 6 7 3\nf 4 3 7 8\n"
        "v -50 -50 0\nv 50 -50 0\nv 50 50 0\nv -50 50 0\nf -4 -3 -2 -1\n")
    s = server_factory({"SettingsVersion": 1.2, "ClockSpeed": 4, "Vehicles": {"A": {"VehicleType": "SimpleFlight"}}},
                       "--site", str(site), "--no-images")
    c = s.client()
    c.enableApiControl(True, "A")
    c.takeoffAsync(vehicle_name="A").join()
    assert not c.simGetCollisionInfo(vehicle_name="A").has_collided
    c.moveToPositionAsync(15, 0, -2, 5, timeout_sec=6, vehicle_name="A").join()  # north, through the wall
    info = c.simGetCollisionInfo(vehicle_name="A")
    assert info.has_collided and info.object_name == "site"
    assert 8.5 < info.position.x_val < 11, info.position.x_val
    # Read-and-reset: past the wall, no new contact, so the next read is clear.
    c.hoverAsync(vehicle_name="A").join()
    again = c.simGetCollisionInfo(vehicle_name="A")
    assert not again.has_collided and again.object_id == -1


def test_box_and_orbit(swarm_server):
    """box.py and orbit.py: a square of moveByVelocityZ legs, then a circle of velocity commands around a centre,
    with the state read between commands."""
    c = swarm_server.client()
    c.enableApiControl(True, "Drone1")
    c.armDisarm(True, "Drone1")
    c.takeoffAsync(vehicle_name="Drone1").join()
    c.moveToZAsync(-6, 3, vehicle_name="Drone1").join()
    start = _pos(c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position)
    for vx, vy in [(2, 0), (0, 2), (-2, 0), (0, -2)]:
        c.moveByVelocityZAsync(vx, vy, -6, 3, vehicle_name="Drone1").join()
    c.hoverAsync(vehicle_name="Drone1").join()
    time.sleep(1.0)
    end = _pos(c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position)
    assert np.linalg.norm(end[:2] - start[:2]) < 1.5, (start, end)
    assert abs(end[2] + 6) < 0.5, end
    # Orbit: radius 4 about a centre 4 m south, 2 m/s, a quarter turn in 16 steps.
    centre = start[:2] + np.array([-4.0, 0.0])
    for _ in range(16):
        p = _pos(c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position)
        r = p[:2] - centre
        tangent = np.array([-r[1], r[0]]) / max(np.linalg.norm(r), 1e-6)
        radial = (4.0 - np.linalg.norm(r)) * r / max(np.linalg.norm(r), 1e-6)
        v = 2.0 * tangent + radial
        c.moveByVelocityZAsync(float(v[0]), float(v[1]), -6, 0.4, vehicle_name="Drone1").join()
    p = _pos(c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position)
    assert abs(np.linalg.norm(p[:2] - centre) - 4.0) < 1.0, p
    assert not c.simGetCollisionInfo(vehicle_name="Drone1").has_collided


def test_low_level_calls_act_on_the_rigid_body(swarm_server):
    """Angles, rates, throttle, motor PWMs and getRotorStates: physics on the quadrotor; a clear error on the
    autopilot model, which has none."""
    c = swarm_server.client()
    c.enableApiControl(True, "Drone1")
    c.armDisarm(True, "Drone1")
    if swarm_server.vehicle == "autopilot":
        with pytest.raises(Exception) as e:
            c.getRotorStates(vehicle_name="Drone1")
        assert "--vehicle quadrotor" in str(e.value)
        with pytest.raises(Exception) as e:
            c.client.call("moveByAngleRatesThrottle", 0, 0, 0, 0.6, 1, "Drone1")
        assert "--vehicle quadrotor" in str(e.value)
        return
    r = c.getRotorStates(vehicle_name="Drone1")
    assert len(r.rotors) == 4 and all(x["speed"] == 0 for x in r.rotors), r.rotors
    c.takeoffAsync(vehicle_name="Drone1").join()
    c.moveToZAsync(-8, 3, vehicle_name="Drone1").join()
    time.sleep(0.5)
    r = c.getRotorStates(vehicle_name="Drone1")
    thrust = sum(x["thrust"] for x in r.rotors)
    assert abs(thrust - 9.81) < 1.0, thrust  # AirSim's generic quad: 1 kg
    assert all(x["speed"] > 300 for x in r.rotors)
    # Diagonal rotors turn the same way: reaction torques cancel in hover, opposite in sign across the diagonals.
    tq = [x["torque_scaler"] for x in r.rotors]
    assert tq[0] * tq[2] < 0 and abs(sum(tq)) < 0.02, tq
    # Motor PWMs above the hover signal (mg / T_max = 0.587) climb.
    z0 = c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position.z_val
    c.moveByMotorPWMsAsync(0.7, 0.7, 0.7, 0.7, 1.0, vehicle_name="Drone1").join()
    s = c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated
    assert s.position.z_val < z0 - 0.5 and s.linear_velocity.z_val < -0.5, (z0, s.position, s.linear_velocity)
    c.moveToZAsync(-8, 3, vehicle_name="Drone1").join()
    # Pitch forward at a held height: it leans nose down and flies north (Drone1 faces north).
    x0 = c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position.x_val
    c.moveByRollPitchYawZAsync(0, 0.2, 0, -8, 2, vehicle_name="Drone1").join()
    k = c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated
    pitch, roll, _ = _euler(k.orientation)
    assert abs(pitch + 0.2) < 0.05 and abs(roll) < 0.05, (pitch, roll)
    assert k.position.x_val > x0 + 1.0 and abs(k.position.z_val + 8) < 0.5, k.position
    c.hoverAsync(vehicle_name="Drone1").join()
    time.sleep(1.0)
    # A yaw rate at a held height: turning left (anticlockwise from above) is a negative NED yaw rate.
    c.moveByAngleRatesZAsync(0, 0, 0.5, -8, 1.5, vehicle_name="Drone1").join()
    k = c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated
    assert abs(k.angular_velocity.z_val + 0.5) < 0.1, k.angular_velocity
    _, _, yaw = _euler(k.orientation)
    assert -1.0 < yaw < -0.3, yaw
    # The yaw mode of a velocity command: face east (NED yaw 90 deg) while flying north.
    c.moveByVelocityZAsync(1, 0, -8, 4, yaw_mode=airsim.YawMode(False, 90), vehicle_name="Drone1").join()
    _, _, yaw = _euler(c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.orientation)
    assert abs(yaw - math.pi / 2) < 0.1, yaw
    # Throttle: roll-pitch-yawrate at the hover throttle holds its height for a moment.
    c.moveByRollPitchYawrateThrottleAsync(0, 0, 0, 0.587, 0.5, vehicle_name="Drone1").join()
    assert abs(c.getMultirotorState(vehicle_name="Drone1").kinematics_estimated.position.z_val + 8) < 1.0
    c.hoverAsync(vehicle_name="Drone1").join()
    c.landAsync(vehicle_name="Drone1").join()
    assert c.getMultirotorState(vehicle_name="Drone1").landed_state == 0
