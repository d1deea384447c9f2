"""What the fast simulator takes from the full stack: one table, each figure with its source.

:func:`full_stack` builds the :class:`~fleet.fastsim.simkin.SimParams` that
:func:`fleet.fastsim.predict.predict` flies when it predicts a ``fleet sim mission`` run.  The
figures are of three kinds, none fitted to a mission time:

* the full stack's own vehicle, weather and position estimate (``fleet/sim/physics.py``: PX4's
  MPC_* gains and limits, the velocity loop's response, the drag towards the air, the gusts;
  ``fleet/sim/sensors.py``: the estimate's wandering bias) and the worker's
  own set-point rules (the 1 s carrot of ``fleet.worker.frames.carrot``, the wind trim of
  ``fleet.worker.trim``), read from those modules, so the simulator flies what they fly;
* the camera as measured (``docs/vision.md``, ``bench/vision_accuracy.py``: recall and the
  localisation error at 3 m; the worker's frame rate and latency), and the gripper as measured
  in full-stack missions (``bench/mission_sim.py``: success per descent, the magnet's radius of
  ``fleet/sim/magnet.py``);
* what the full stack spends that this simulator does not fly: the start-up before the drones
  are at search altitude (processes, PX4 ready, arming), from the full stack's timelines.

``MEASURED`` keeps the full-stack figures the checks compare against (``tests/unit/
test_fastsim_calibration.py``: the pick times and success this model gives stay within the
measured spread).  ``bench/mission_sim.py`` prints its runs' figures in this shape
(``calibration``), so a new full-stack run can be compared with the table and the table updated.
"""

from __future__ import annotations

from fleet.fastsim.simkin import SimParams
from fleet.sim.physics import Limits, wind
from fleet.sim.sensors import EstimatorSpec
from fleet.worker.frames import carrot

# bench/mission_sim.py --runs 5 (session 7, the picking of issue 11's drift filter; wind 3 m/s,
# gusts 1 m/s): 30 of 34 descents held; every pick that failed a descent failed one, and
# took longest in its run (24.94, 25.89, 26.5, 27.75 s), so the others held at the first
# descent: 14.71-21.45 s from "object seen" to the grasp (26 picks); the diagnosis run of
# seed 4 (session 6, report.json timelines): 10.3-11.4 s from the mission's start to "at search
# altitude", drops 6.4-7.0 s.
MEASURED = {
    "pick_success_per_descent": 30 / 34,
    "pick_first_descent_s": (14.71, 14.85, 14.85, 15.04, 15.05, 15.09, 15.19, 15.35, 15.44,
                             15.49, 15.6, 15.65, 15.85, 15.89, 15.9, 16.2, 16.34, 16.39, 16.45,
                             16.8, 17.04, 17.59, 17.75, 18.14, 19.0, 21.45),
    "pick_one_failure_s": (24.94, 25.89, 26.5, 27.75),
    "to_search_alt_s": (10.34, 10.36, 11.35),
    "drop_s": (6.4, 6.55, 6.75, 6.85, 6.95, 7.01),
}
VISION_RECALL = 0.952  # docs/vision.md, condition "all" (blur, JPEG, shadows, distractors)
VISION_ERR_3M_P50_M = 0.018  # docs/vision.md: localisation error at 3 m, median 1.7-2.0 cm
EST_FAST_M = 0.02  # docs/worker.md: the position estimate's fast wander (2 cm over 1.5 s)
MAGNET_RADIUS_M = 0.08  # fleet/sim/magnet.py: takes a disc within 8 cm
# docs/mission.md: the worker's vision thread in the full stack, 12 frames/s, each fix 0.23 s
# from its frame's capture to the FSM
FRAME_PERIOD_S = 1 / 12
FRAME_LATENCY_S = 0.23
CAMERA_ABOVE_PAD_M = 0.2  # fleet worker --camera-above-pad-m's default (and the simulator's)
CARROT_S = 1.0  # fleet.worker.frames.carrot's horizon: a set-point speed x 1 s ahead
# the fast simulator's own climb to search altitude is 2.2-3.0 s with these physics
# (tests/unit/test_fastsim_calibration.py); the rest of the full stack's 10.3-11.4 s is start-up
START_UP_S = 10.36 - 2.8


def full_stack(wind_m_s: float = 3.0, wind_gust_m_s: float = 1.0, gust_m_s2: float = 0.0,
               gps_drift_m: float = EstimatorSpec().bias_sigma_h_m) -> SimParams:
    """The preset for ``fleet sim mission --wind-m-s W --wind-gust-m-s G --gust-m-s2 A
    --gps-drift-m D`` (its defaults: 3 m/s, 1 m/s, 0, 0.7 m; the wind's direction comes from
    the seed)."""
    lim = Limits()
    w = wind(wind_m_s, 0.0, wind_gust_m_s, gust_m_s2)
    assert carrot((0.0, 0.0, 0.0), (10.0, 0.0, 0.0), 1.0) == (CARROT_S, 0.0, 0.0)
    # a radial error of p50 r is a per-axis sigma of r / 1.177; it grows with the height
    per_m = VISION_ERR_3M_P50_M / 1.177 / 3.0
    return SimParams(p_detect_centre=VISION_RECALL, noise_base_m=EST_FAST_M, noise_per_m=per_m,
                     pick_success=MEASURED["pick_success_per_descent"],
                     grip_radius_m=MAGNET_RADIUS_M, gust_m_s=0.0, lag_s=lim.vel_tau_s,
                     gain_1_s=lim.xy_p, z_gain_1_s=lim.z_p, vz_max_m_s=lim.z_vel_up_m_s,
                     vz_down_m_s=lim.z_vel_down_m_s, acc_hor_m_s2=lim.acc_hor_m_s2,
                     carrot_s=CARROT_S, wind_m_s=wind_m_s, wind_gust_m_s=w.wind_gust_m_s,
                     wind_gust_tau_s=w.wind_gust_tau_s, drag_per_s=w.drag_per_s,
                     accel_gust_m_s2=w.gust_sigma_m_s2, accel_gust_tau_s=w.gust_tau_s, trim=True,
                     frame_period_s=FRAME_PERIOD_S, frame_latency_s=FRAME_LATENCY_S,
                     est_bias_sigma_m=gps_drift_m, est_bias_tau_s=EstimatorSpec().bias_tau_s,
                     est_bias_smooth_s=EstimatorSpec().bias_smooth_s,
                     camera_above_pad_m=CAMERA_ABOVE_PAD_M)
