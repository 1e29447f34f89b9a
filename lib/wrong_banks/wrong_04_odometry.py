"""The bank of assignment 04_odometry (the convention: :mod:`wrong_banks.bank`).

``WRONG``: solution cells with one typical mistake each, written with numpy and math;
``RIGHT``: correct solutions written another way.
"""

from __future__ import annotations

from wrong_banks.bank import Bank, Wrong

ASSIGNMENT = "04_odometry"

WRONG = Bank(ASSIGNMENT)
WRONG += [
    Wrong(
        "wrap_angle with atan2(sin, cos): pi maps to +pi",
        "wrap_angle",
        """
def wrap_angle(theta):
    t = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("theta must be finite")
    w = np.arctan2(np.sin(t), np.cos(t))
    return float(w) if w.ndim == 0 else w
""",
        "wrap_angle_tests",
        hint="pi itself maps to -pi",
    ),
    Wrong(
        "wrap_angle removes one turn only",
        "wrap_angle",
        """
def wrap_angle(theta):
    t = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("theta must be finite")
    w = np.where(t >= np.pi, t - 2 * np.pi, np.where(t < -np.pi, t + 2 * np.pi, t))
    return float(w) if w.ndim == 0 else w
""",
        "wrap_angle_tests",
        hint="one subtraction of 2 pi is not enough",
    ),
    Wrong(
        "wrap_angle accepts nan",
        "wrap_angle",
        """
def wrap_angle(theta):
    t = np.asarray(theta, dtype=float)
    w = t - 2 * np.pi * np.floor((t + np.pi) / (2 * np.pi))
    return float(w) if w.ndim == 0 else w
""",
        "wrap_angle_hidden_tests",
    ),
    Wrong(
        "encoder counts without the x4 of quadrature decoding",
        "encoder_to_travel",
        """
def encoder_to_travel(counts, cpr, wheel_radius):
    counts = np.asarray(counts, dtype=float)
    cpr = np.asarray(cpr, dtype=float)
    r = np.asarray(wheel_radius, dtype=float)
    if np.any(cpr <= 0) or np.any(r <= 0):
        raise ValueError("cpr and wheel_radius must be > 0")
    travel = r * 2 * np.pi * counts / cpr
    return float(travel) if travel.ndim == 0 else travel
""",
        "encoder_to_travel_tests",
        hint="4 counts per cycle",
    ),
    Wrong(
        "wheel angle in degrees for radians",
        "encoder_to_travel",
        """
def encoder_to_travel(counts, cpr, wheel_radius):
    counts = np.asarray(counts, dtype=float)
    cpr = np.asarray(cpr, dtype=float)
    r = np.asarray(wheel_radius, dtype=float)
    if np.any(cpr <= 0) or np.any(r <= 0):
        raise ValueError("cpr and wheel_radius must be > 0")
    angle = 360 * counts / (4 * cpr)
    travel = r * angle
    return float(travel) if travel.ndim == 0 else travel
""",
        "encoder_to_travel_tests",
        hint="degrees where radians are expected",
    ),
    Wrong(
        "odometry step along theta instead of theta + dtheta/2",
        "diff_drive_step",
        """
def diff_drive_step(pose, ds_left, ds_right, wheelbase):
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0):
        raise ValueError("pose must have shape (..., 3) and wheelbase > 0")
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    ds = (ds_right + ds_left) / 2
    dtheta = (ds_right - ds_left) / wheelbase
    theta_new = theta + dtheta
    theta_new = theta_new - 2 * np.pi * np.floor((theta_new + np.pi) / (2 * np.pi))
    return np.stack(np.broadcast_arrays(x + ds * np.cos(theta), y + ds * np.sin(theta),
                                        theta_new), axis=-1)
""",
        "diff_drive_step_tests",
        hint="not along theta",
    ),
    Wrong(
        "wheelbase halved in the turn",
        "diff_drive_step",
        """
def diff_drive_step(pose, ds_left, ds_right, wheelbase):
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0):
        raise ValueError("pose must have shape (..., 3) and wheelbase > 0")
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    ds = (ds_right + ds_left) / 2
    dtheta = (ds_right - ds_left) / (wheelbase / 2)
    mid = theta + dtheta / 2
    theta_new = theta + dtheta
    theta_new = theta_new - 2 * np.pi * np.floor((theta_new + np.pi) / (2 * np.pi))
    return np.stack(np.broadcast_arrays(x + ds * np.cos(mid), y + ds * np.sin(mid),
                                        theta_new), axis=-1)
""",
        "diff_drive_step_tests",
        hint="whole axle length",
    ),
    Wrong(
        "new heading not wrapped",
        "diff_drive_step",
        """
def diff_drive_step(pose, ds_left, ds_right, wheelbase):
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0):
        raise ValueError("pose must have shape (..., 3) and wheelbase > 0")
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    ds = (ds_right + ds_left) / 2
    dtheta = (ds_right - ds_left) / wheelbase
    mid = theta + dtheta / 2
    return np.stack(np.broadcast_arrays(x + ds * np.cos(mid), y + ds * np.sin(mid),
                                        theta + dtheta), axis=-1)
""",
        "diff_drive_step_tests",
        hint="wrap the new heading",
    ),
    Wrong(
        "start pose left out of the dead-reckoning log",
        "integrate_odometry",
        """
def integrate_odometry(pose0, ds_left, ds_right, wheelbase):
    pose0 = np.asarray(pose0, dtype=float)
    if pose0.shape[-1] != 3 or np.ndim(wheelbase) != 0 or not wheelbase > 0:
        raise ValueError("pose0 must have shape (..., 3) and wheelbase > 0")
    dl, dr = np.broadcast_arrays(np.atleast_1d(ds_left), np.atleast_1d(ds_right))
    x, y, theta = pose0[..., 0], pose0[..., 1], pose0[..., 2]
    poses = []
    for k in range(dl.shape[-1]):
        ds = (dr[..., k] + dl[..., k]) / 2
        dtheta = (dr[..., k] - dl[..., k]) / wheelbase
        x = x + ds * np.cos(theta + dtheta / 2)
        y = y + ds * np.sin(theta + dtheta / 2)
        theta = theta + dtheta
        wrapped = theta - 2 * np.pi * np.floor((theta + np.pi) / (2 * np.pi))
        poses.append(np.stack(np.broadcast_arrays(x, y, wrapped), axis=-1))
    return np.stack(poses, axis=-2)
""",
        "integrate_odometry_tests",
        hint="n + 1 poses",
    ),
    Wrong(
        "dead-reckoning log indexed along the first axis",
        "integrate_odometry",
        """
def integrate_odometry(pose0, ds_left, ds_right, wheelbase):
    pose0 = np.asarray(pose0, dtype=float)
    if pose0.shape[-1] != 3 or np.ndim(wheelbase) != 0 or not wheelbase > 0:
        raise ValueError("pose0 must have shape (..., 3) and wheelbase > 0")
    dl, dr = np.broadcast_arrays(np.atleast_1d(ds_left), np.atleast_1d(ds_right))
    x, y, theta = pose0[..., 0], pose0[..., 1], pose0[..., 2]
    poses = [np.stack(np.broadcast_arrays(x, y, theta), axis=-1)]
    for k in range(len(dl)):
        ds = (dr[k] + dl[k]) / 2
        dtheta = (dr[k] - dl[k]) / wheelbase
        x = x + ds * np.cos(theta + dtheta / 2)
        y = y + ds * np.sin(theta + dtheta / 2)
        theta = theta + dtheta
        poses.append(np.stack(np.broadcast_arrays(x, y, theta), axis=-1))
    poses = np.stack(poses, axis=-2)
    poses[..., 2] = poses[..., 2] - 2 * np.pi * np.floor((poses[..., 2] + np.pi) / (2 * np.pi))
    return poses
""",
        "integrate_odometry_hidden_tests",
    ),
    Wrong(
        "ICC on the wrong side of the robot",
        "icc_step",
        """
def icc_step(pose, v_left, v_right, wheelbase, dt):
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0) or np.any(np.asarray(dt) <= 0):
        raise ValueError("pose must have shape (..., 3), wheelbase > 0 and dt > 0")
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    omega = (v_right - v_left) / wheelbase
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = wheelbase / 2 * (v_left + v_right) / (v_right - v_left)
        cx, cy = x + radius * np.sin(theta), y - radius * np.cos(theta)
        c, s = np.cos(omega * dt), np.sin(omega * dt)
        x_arc = c * (x - cx) - s * (y - cy) + cx
        y_arc = s * (x - cx) + c * (y - cy) + cy
    v = (v_right + v_left) / 2
    straight = np.asarray(v_right) == np.asarray(v_left)
    x_new = np.where(straight, x + v * dt * np.cos(theta), x_arc)
    y_new = np.where(straight, y + v * dt * np.sin(theta), y_arc)
    theta_new = theta + omega * dt
    theta_new = theta_new - 2 * np.pi * np.floor((theta_new + np.pi) / (2 * np.pi))
    return np.stack(np.broadcast_arrays(x_new, y_new, theta_new), axis=-1)
""",
        "icc_step_tests",
        hint="ICC lies to the left",
    ),
    Wrong(
        "ICC rotation by omega instead of omega * dt",
        "icc_step",
        """
def icc_step(pose, v_left, v_right, wheelbase, dt):
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0) or np.any(np.asarray(dt) <= 0):
        raise ValueError("pose must have shape (..., 3), wheelbase > 0 and dt > 0")
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    omega = (v_right - v_left) / wheelbase
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = wheelbase / 2 * (v_left + v_right) / (v_right - v_left)
        cx, cy = x - radius * np.sin(theta), y + radius * np.cos(theta)
        c, s = np.cos(omega), np.sin(omega)
        x_arc = c * (x - cx) - s * (y - cy) + cx
        y_arc = s * (x - cx) + c * (y - cy) + cy
    v = (v_right + v_left) / 2
    straight = np.asarray(v_right) == np.asarray(v_left)
    x_new = np.where(straight, x + v * dt * np.cos(theta), x_arc)
    y_new = np.where(straight, y + v * dt * np.sin(theta), y_arc)
    theta_new = theta + omega
    theta_new = theta_new - 2 * np.pi * np.floor((theta_new + np.pi) / (2 * np.pi))
    return np.stack(np.broadcast_arrays(x_new, y_new, theta_new), axis=-1)
""",
        "icc_step_tests",
        hint="omega * dt",
    ),
    Wrong(
        "straight line (v_r = v_l) not handled in the ICC step",
        "icc_step",
        """
def icc_step(pose, v_left, v_right, wheelbase, dt):
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0) or np.any(np.asarray(dt) <= 0):
        raise ValueError("pose must have shape (..., 3), wheelbase > 0 and dt > 0")
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    v_left, v_right = np.asarray(v_left, dtype=float), np.asarray(v_right, dtype=float)
    omega = (v_right - v_left) / wheelbase
    radius = wheelbase / 2 * (v_left + v_right) / (v_right - v_left)
    cx, cy = x - radius * np.sin(theta), y + radius * np.cos(theta)
    c, s = np.cos(omega * dt), np.sin(omega * dt)
    x_new = c * (x - cx) - s * (y - cy) + cx
    y_new = s * (x - cx) + c * (y - cy) + cy
    theta_new = theta + omega * dt
    theta_new = theta_new - 2 * np.pi * np.floor((theta_new + np.pi) / (2 * np.pi))
    return np.stack(np.broadcast_arrays(x_new, y_new, theta_new), axis=-1)
""",
        "icc_step_tests",
        hint="drives straight",
    ),
]

#: The applied task: scale and wheelbase from a logged square run.
_SQUARE_HEAD = """
def calibrate_square_run(ds_left, ds_right, side, laps):
    dl = np.asarray(ds_left, dtype=float)
    dr = np.asarray(ds_right, dtype=float)
    if dl.ndim != 1 or dl.size == 0 or dr.shape != dl.shape or not side > 0:
        raise ValueError("ds_left and ds_right must be 1-D logs of one length, side > 0")
    if not isinstance(laps, (int, np.integer)) or isinstance(laps, bool) or laps < 1:
        raise ValueError("laps must be an integer >= 1")
    if not np.all(np.isfinite(dl)) or not np.all(np.isfinite(dr)):
        raise ValueError("the logs must be finite")
    if not np.sum(dl + dr) > 0 or not np.sum(dr - dl) > 0:
        raise ValueError("the run must go forward and counter-clockwise")
"""

WRONG += [
    Wrong(
        "square run: wheelbase without the scale correction",
        "calibrate_square_run",
        _SQUARE_HEAD
        + """
    scale = 4 * side * laps / (np.sum(dl + dr) / 2)
    return float(scale), float(np.sum(dr - dl) / (2 * np.pi * laps))
""",
        "calibrate_square_run_tests",
        hint="with the scale s",
    ),
    Wrong(
        "square run: one full turn for the whole run, whatever the laps",
        "calibrate_square_run",
        _SQUARE_HEAD
        + """
    scale = 4 * side * laps / (np.sum(dl + dr) / 2)
    return float(scale), float(scale * np.sum(dr - dl) / (2 * np.pi))
""",
        "calibrate_square_run_tests",
        hint="divide by 2 pi N",
    ),
    Wrong(
        "square run: scale inverted (logged over true distance)",
        "calibrate_square_run",
        _SQUARE_HEAD
        + """
    scale = (np.sum(dl + dr) / 2) / (4 * side * laps)
    return float(scale), float(scale * np.sum(dr - dl) / (2 * np.pi * laps))
""",
        "calibrate_square_run_tests",
        hint="not its inverse",
    ),
    Wrong(
        "square run: distance from the absolute wheel travels (turns counted)",
        "calibrate_square_run",
        _SQUARE_HEAD
        + """
    scale = 4 * side * laps / (np.sum(np.abs(dl) + np.abs(dr)) / 2)
    return float(scale), float(scale * np.sum(dr - dl) / (2 * np.pi * laps))
""",
        "calibrate_square_run_tests",
        hint="with signs",
    ),
    Wrong(
        "square run: laps not checked (0 divides by zero, 1.5 accepted)",
        "calibrate_square_run",
        """
def calibrate_square_run(ds_left, ds_right, side, laps):
    dl = np.asarray(ds_left, dtype=float)
    dr = np.asarray(ds_right, dtype=float)
    if dl.ndim != 1 or dl.size == 0 or dr.shape != dl.shape or not side > 0:
        raise ValueError("ds_left and ds_right must be 1-D logs of one length, side > 0")
    if not np.sum(dl + dr) > 0 or not np.sum(dr - dl) > 0:
        raise ValueError("the run must go forward and counter-clockwise")
    scale = 4 * side * laps / (np.sum(dl + dr) / 2)
    return float(scale), float(scale * np.sum(dr - dl) / (2 * np.pi * laps))
""",
        "calibrate_square_run_hidden_tests",
    ),
    Wrong(
        "diff_drive_step returns a list",
        "diff_drive_step",
        """
def diff_drive_step(pose, ds_left, ds_right, wheelbase):
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 0 or pose.shape[-1] != 3 or np.any(np.asarray(wheelbase) <= 0):
        raise ValueError("pose must have shape (..., 3) and wheelbase > 0")
    ds = (np.asarray(ds_right) + np.asarray(ds_left)) / 2
    dtheta = (np.asarray(ds_right) - np.asarray(ds_left)) / wheelbase
    x = pose[..., 0] + ds * np.cos(pose[..., 2] + dtheta / 2)
    y = pose[..., 1] + ds * np.sin(pose[..., 2] + dtheta / 2)
    theta = pose[..., 2] + dtheta
    theta = theta - 2 * np.pi * np.floor((theta + np.pi) / (2 * np.pi))
    return np.stack(np.broadcast_arrays(x, y, theta), axis=-1).tolist()
""",
        "diff_drive_step_tests",
        hint="returned: a list",
    ),
    Wrong(
        "encoder_to_travel with a renamed parameter (radius, not wheel_radius)",
        "encoder_to_travel",
        """
def encoder_to_travel(counts, cpr, radius):
    counts = np.asarray(counts, dtype=float)
    cpr = np.asarray(cpr, dtype=float)
    r = np.asarray(radius, dtype=float)
    if not (np.all(np.isfinite(counts)) and np.all(np.isfinite(cpr)) and np.all(np.isfinite(r))):
        raise ValueError("inputs must be finite")
    if np.any(cpr <= 0) or np.any(r <= 0):
        raise ValueError("cpr and radius must be > 0")
    travel = r * 2 * np.pi * counts / (4 * cpr)
    return float(travel) if travel.ndim == 0 else travel
""",
        "encoder_to_travel_tests",
        hint="the parameters must",
    ),
]

#: Label -> a piece of the hint the catching cell must print.


# ----------------------------------------------------------------------------- right ones
#: Correct solutions written differently from the source notebook's: wrap_angle with
#: np.mod, the dead reckoning vectorised with cumulative sums, the arc in the
#: "x - R sin(theta) + R sin(theta + omega dt)" form, the square-run calibration from mean
#: travels per interval. They must get full marks too.
ALTERNATIVES = {
    "wrap_angle": """
def wrap_angle(theta):
    t = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError("theta must be finite")
    w = np.mod(t + np.pi, 2 * np.pi) - np.pi
    return float(w) if w.ndim == 0 else w
""",
    "integrate_odometry": """
def integrate_odometry(pose0, ds_left, ds_right, wheelbase):
    pose0 = np.asarray(pose0, dtype=float)
    if pose0.ndim == 0 or pose0.shape[-1] != 3:
        raise ValueError("pose0 must have shape (..., 3)")
    if np.ndim(wheelbase) != 0 or not wheelbase > 0:
        raise ValueError("wheelbase must be one number > 0")
    dl, dr = np.broadcast_arrays(np.atleast_1d(ds_left), np.atleast_1d(ds_right))
    batch, n = np.broadcast_shapes(pose0.shape[:-1], dl.shape[:-1]), dl.shape[-1]
    ds = np.broadcast_to((dr + dl) / 2, batch + (n,))
    dtheta = np.broadcast_to((dr - dl) / wheelbase, batch + (n,))
    start = np.broadcast_to(pose0, batch + (3,))
    after = start[..., 2:3] + np.cumsum(dtheta, axis=-1)
    mid = after - dtheta / 2
    out = np.empty(batch + (n + 1, 3))
    out[..., 0, :] = start
    out[..., 1:, 0] = start[..., 0:1] + np.cumsum(ds * np.cos(mid), axis=-1)
    out[..., 1:, 1] = start[..., 1:2] + np.cumsum(ds * np.sin(mid), axis=-1)
    out[..., 1:, 2] = after
    out[..., 2] = np.mod(out[..., 2] + np.pi, 2 * np.pi) - np.pi
    return out
""",
    "icc_step": """
def icc_step(pose, v_left, v_right, wheelbase, dt):
    pose = np.asarray(pose, dtype=float)
    if pose.ndim == 0 or pose.shape[-1] != 3:
        raise ValueError("pose must have shape (..., 3)")
    if np.any(np.asarray(wheelbase) <= 0) or np.any(np.asarray(dt) <= 0):
        raise ValueError("wheelbase and dt must be > 0")
    vl, vr = np.asarray(v_left, dtype=float), np.asarray(v_right, dtype=float)
    x, y, theta = pose[..., 0], pose[..., 1], pose[..., 2]
    omega = (vr - vl) / wheelbase
    v = (vr + vl) / 2
    new = theta + omega * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        r = v / omega
        x_arc = x - r * np.sin(theta) + r * np.sin(new)
        y_arc = y + r * np.cos(theta) - r * np.cos(new)
    x_new = np.where(vr == vl, x + v * dt * np.cos(theta), x_arc)
    y_new = np.where(vr == vl, y + v * dt * np.sin(theta), y_arc)
    new = np.mod(new + np.pi, 2 * np.pi) - np.pi
    return np.stack(np.broadcast_arrays(x_new, y_new, new), axis=-1)
""",
    "calibrate_square_run": """
def calibrate_square_run(ds_left, ds_right, side, laps):
    dl, dr = np.asarray(ds_left, dtype=float), np.asarray(ds_right, dtype=float)
    if dl.ndim != 1 or len(dl) == 0 or dr.shape != dl.shape:
        raise ValueError("ds_left and ds_right must be 1-D logs of the same length")
    if not np.isfinite(dl).all() or not np.isfinite(dr).all() or not side > 0:
        raise ValueError("the logs must be finite and side > 0")
    if type(laps) is bool or int(laps) != laps or laps < 1:
        raise ValueError("laps must be an integer >= 1")
    # the mean travel per interval and the mean heading change per interval
    n = len(dl)
    scale = 4 * side * laps / (n * np.mean((dl + dr) / 2))
    turn_per_step = np.mean(scale * (dr - dl))
    if not scale > 0 or not turn_per_step > 0:
        raise ValueError("the run must go forward and counter-clockwise")
    return float(scale), float(n * turn_per_step / (2 * math.pi * laps))
""",
}

#: Correct submissions written another way (name -> {function: source}): full marks.
RIGHT = {"alternatives": ALTERNATIVES}
