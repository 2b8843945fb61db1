"""The motors' energy and the cost of transport (issue #22, energy measured): the twin's accumulator
(twin.control_loop.accumulate_energy) against hand computations on runs recorded at every control period,
its timestep convergence, the DC motor's energy balance, and the gait summary's steady figures."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from controllers.gaits import gait_from_params
from purcell_twin.runs.gait_runs import energy_reason, run_gait, swimmer_length, total_mass
from purcell_twin.settings import config
from tests.conftest import HoldShape
from twin import control_loop
from twin.trajectory import NO_HEADWAY, gait_summary, steady_energy, transport
from twin.twin_plant import TwinPlant

PERIOD_S, CYCLES = 1.0, 6  # short gait cycles, the fewest steady ones (the last three)


def twin_run(record_every: int | None = 1, cycles: int = CYCLES, **dotted) -> tuple[TwinPlant, object]:
    params = config.load(dotted={"gait.period_s": PERIOD_S, **dotted})
    plant = TwinPlant(params)
    return plant, plant.run_gait(gait_from_params(params), cycles, record_every=record_every)


@dataclass
class ByHand:
    """Per motor (rear, front) over some control periods, J: from the record's samples at every period's
    end (its voltage, the current MuJoCo computed in its last physics step, the joint angles)."""

    drawn: np.ndarray  # sum of T max(V i, 0): the electrical energy drawn, none regenerated
    signed: np.ndarray  # sum of T V i
    positive_work: np.ndarray  # sum of max(G K i dalpha, 0): the joint torque over the period's angle change
    work: np.ndarray  # sum of G K i dalpha
    copper: np.ndarray  # sum of T i^2 R
    stagger: np.ndarray  # the discretisation bound (see by_hand)


def by_hand(plant: TwinPlant, traj, rows: slice) -> ByHand:
    """The energies of the periods ending at record ``rows`` (a run recorded at every control period), with
    the model's own motor constants. The sampled current is MuJoCo's at the start of a period's last
    physics step, while the accumulator integrates the power over the joint speed at the period's ends, and
    the angle change gives the period's mean speed: they differ by one physics step h's change of the joint
    speed, which the period-mean speeds' change over a period T estimates (times h / T). ``stagger`` is the
    torque's work against that change, sum of G K |i| |d omega_mean| h: the bound these hand rules agree
    with the accumulator and with the motor's energy balance within (measured: within half of it on the
    square, circle and bisquare gaits, every hydro model, periods 1 s and 4 s)."""
    m, act = plant.model, plant.act
    resistance, motorconst, gear = m.actuator_gainprm[act, 0], m.actuator_gainprm[act, 1], m.actuator_gear[act, 0]
    period, h = plant.control_period_s, m.opt.timestep
    v, i = traj.extra["voltage"][rows], traj.extra["current"][rows]
    dalpha = np.diff(traj.alpha, axis=0)[rows.start - 1 : rows.stop - 1]
    omega_mean = np.diff(traj.alpha, axis=0) / period
    change = np.abs(np.diff(omega_mean, axis=0, prepend=0.0))[rows.start - 1 : rows.stop - 1]
    torque = gear * motorconst * i  # at the joint
    return ByHand(
        drawn=period * np.maximum(v * i, 0.0).sum(axis=0),
        signed=period * (v * i).sum(axis=0),
        positive_work=np.maximum(torque * dalpha, 0.0).sum(axis=0),
        work=(torque * dalpha).sum(axis=0),
        copper=period * (i**2 * resistance).sum(axis=0),
        stagger=(np.abs(torque) * change * h).sum(axis=0),
    )


def steady_rows(plant: TwinPlant, traj) -> slice:
    """The record rows (one per control period) of the steady cycles, the last CYCLES // 2."""
    per_cycle = round(PERIOD_S / plant.control_period_s)
    return slice((traj.cycles // 2) * per_cycle + 1, traj.cycles * per_cycle + 1)


def test_the_current_is_algebraic_in_the_models_own_dcmotor_parameters():
    """The dcmotor has no electrical state (no inductance: no activation) and no bias of its own (cogging,
    friction): MuJoCo's force is K (V - K G omega) / R with R, K its gain parameters and G its gear, so the
    current is algebraic; the accumulator of a period at a constant joint speed gives T max(V i, 0) and
    T max(G K i omega, 0) exactly."""
    plant = TwinPlant(config.load())
    m, d, act, dof = plant.model, plant.data, plant.act, plant.joint_dof
    assert all(m.actuator_gaintype[act] == mujoco.mjtGain.mjGAIN_DCMOTOR)
    assert all(m.actuator_biastype[act] == mujoco.mjtBias.mjBIAS_DCMOTOR)
    assert all(m.actuator_actnum[act] == 0) and not m.actuator_dynprm[act].any()
    assert not m.actuator_biasprm[act].any()
    resistance, motorconst, gear = m.actuator_gainprm[act, 0], m.actuator_gainprm[act, 1], m.actuator_gear[act, 0]
    period = plant.control_period_s
    rng = np.random.default_rng(22)
    for _ in range(20):
        voltage, omega = rng.uniform(-6.0, 6.0, 2), rng.uniform(-0.2, 0.2, 2)  # both regimes: V i < 0 and > 0
        d.ctrl[act], d.qvel[dof] = voltage, omega
        mujoco.mj_forward(m, d)
        current = (voltage - motorconst * gear * omega) / resistance
        np.testing.assert_allclose(d.actuator_force[act] / motorconst, current, rtol=1e-12, atol=1e-15)
        energy = np.zeros(4)
        control_loop.accumulate_energy(energy, omega.copy(), d.ctrl, d.qvel, *plant._metered)
        np.testing.assert_allclose(energy[:2], period * np.maximum(voltage * current, 0.0), rtol=1e-12, atol=1e-18)
        torque_power = gear * d.actuator_force[act] * omega  # joint torque times joint speed
        np.testing.assert_allclose(energy[2:], period * np.maximum(torque_power, 0.0), rtol=1e-12, atol=1e-18)


def test_the_cost_of_transport_matches_a_hand_computation_on_a_run_recorded_every_period():
    """A short square gait recorded at every control period: the electrical energy drawn over the steady
    cycles from the recorded voltage and current (rectangle rule, V i < 0 counting 0), the positive work
    from the joint torque and the angles, the distance from the central link's world positions (a chord's
    length is the same in any frame), over m g d with the model's total mass, agree with the summary's.
    The electrical power is linear in the joint speed, so the sampled rule (at the default two physics steps
    per period, the period's midpoint) and the accumulator's trapezoid differ by the speed's curvature within
    a period and where the power changes sign in one (the PD's chatter on the quantised encoders): within
    1 % (measured 0.14 % here, at most 0.57 % over the square, circle and bisquare gaits, every hydro model,
    periods 1 s and 4 s). The work within the stagger of by_hand (measured 0.29 of it here)."""
    plant, traj = twin_run()
    params = plant.params
    mass = total_mass(params)
    assert mass == pytest.approx(mujoco.mj_getTotalmass(plant.model), rel=1e-12)
    summary = gait_summary(traj, swimmer_length(params), mass, None)
    steady = summary["steady"]
    assert steady is not None and steady["energy_reason"] is None and summary["total_mass_kg"] == mass
    hand = by_hand(plant, traj, steady_rows(plant, traj))
    ends = [round(k * PERIOD_S / plant.control_period_s) for k in range(CYCLES // 2, CYCLES + 1)]
    distance = np.linalg.norm(np.diff(traj.pose[ends, :2], axis=0), axis=1).sum()
    assert steady["distance_m"] == pytest.approx(distance, rel=1e-12)
    assert steady["speed_mps"] == pytest.approx(distance / (len(ends) - 1) / PERIOD_S, rel=1e-12)
    weight_distance = mass * 9.80665 * distance
    assert steady["electrical_energy_j"] == pytest.approx(hand.drawn.sum(), rel=1e-2)
    assert steady["cost_of_transport"] == pytest.approx(hand.drawn.sum() / weight_distance, rel=1e-2)
    tolerance = hand.stagger.sum()
    assert 0 < tolerance < 0.05 * hand.positive_work.sum()  # the bound is tight enough to mean something
    assert steady["mechanical_cost_of_transport"] == pytest.approx(
        hand.positive_work.sum() / weight_distance, abs=tolerance / weight_distance
    )
    _, work = steady_energy(traj)
    assert steady["mechanical_cost_of_transport"] == pytest.approx(work / weight_distance, rel=1e-12)


def test_the_energy_does_not_depend_on_the_sample_rate_and_restarts_at_a_reset():
    """The energies are added up every control period whatever the record's rate: the same to the last bit
    at the samples two rates share; a reset zeroes them (the same run again gives the same record)."""
    plant, every = twin_run(record_every=1, cycles=2)
    _, sparse = twin_run(record_every=5, cycles=2)
    for series in ("electrical_energy_j", "positive_work_j"):
        np.testing.assert_array_equal(sparse.extra[series][1:], every.extra[series][5::5], err_msg=series)
        assert every.extra[series][0].tolist() == [0.0, 0.0]
    again = plant.run_gait(gait_from_params(plant.params), 2, record_every=1)  # run_gait resets the plant
    for series in ("electrical_energy_j", "positive_work_j"):
        np.testing.assert_array_equal(again.extra[series], every.extra[series], err_msg=series)


def test_the_energy_per_cycle_converges_with_the_timestep():
    """Energy per steady cycle at sim.timestep_s and five times finer (pd.rate_hz unchanged, so the same
    accumulator periods): within 1 %. Measured: 0.36 % electrical and 0.02 % mechanical here (square,
    period 1 s, morison), first order in the step (the default step is 0.45 % from a 20 us step); at most
    1.06 % and 0.79 % over the square, circle and bisquare gaits, every hydro model, periods 1 s and 4 s.
    The accumulator's own quadrature error, its trapezoid on the period's ends against the trapezoid over
    every physics step, is below 2e-3 of either figure on those gaits and does not shrink with the step."""
    energies = []
    for step in (0.0025, 0.0005):
        _, traj = twin_run(record_every=None, cycles=3, **{"sim.timestep_s": step})
        energies.append(np.array(steady_energy(traj)))
    coarse, fine = energies
    np.testing.assert_allclose(coarse, fine, rtol=1e-2)
    assert not np.array_equal(coarse, fine)


def test_a_motor_held_against_its_stop_draws_only_its_copper_loss():
    """A swimmer held still: at its start shape in still water the PD applies nothing and nothing is drawn;
    with its joints pressed against their stops by the PD (no motion), each motor draws V i = i^2 R (within
    1e-6) and does no positive mechanical work (below 1e-6 of it)."""
    params = config.load()
    plant = TwinPlant(params)
    gait = gait_from_params(params)
    plant.reset(shape=gait.start)
    plant.advance(0.5, record_every=1)
    held = plant.trajectory()
    assert not held.extra["electrical_energy_j"].any() and not held.extra["positive_work_j"].any()
    plant.reset(shape=(1.5, -1.5))  # near the stops (joint limit pi/2)
    plant.set_reference(HoldShape((2.0, -2.0)))  # beyond them
    plant.advance(1.0, record_every=1)
    traj = plant.trajectory()
    half = len(traj.t) // 2  # settled against the stops
    assert np.ptp(traj.alpha[half:], axis=0).max() < 1e-6
    hand = by_hand(plant, traj, slice(half + 1, len(traj.t)))
    drawn = traj.extra["electrical_energy_j"][-1] - traj.extra["electrical_energy_j"][half]
    work = traj.extra["positive_work_j"][-1] - traj.extra["positive_work_j"][half]
    assert drawn.min() > 0.01  # pressed hard: about 0.2 W each
    np.testing.assert_allclose(drawn, hand.copper, rtol=1e-6)
    assert (work >= 0).all() and (work < 1e-6 * drawn).all()


def test_the_motors_energy_balance_holds_over_every_cycle():
    """Over every cycle of a gait and per motor: electrical energy drawn >= positive mechanical work > 0
    (an efficiency below 1), the work as by hand within the stagger of by_hand; the DC motor's balance
    V i = i^2 R + K G omega i from the record (electrical minus the joint's work, negative work included, is
    the copper loss) within the same (measured: within half of it); and the energy drawn (none
    regenerated) minus that work at least the copper loss, within the same."""
    plant, traj = twin_run()
    per_cycle = round(PERIOD_S / plant.control_period_s)
    electrical, positive = traj.extra["electrical_energy_j"], traj.extra["positive_work_j"]
    for k in range(CYCLES):
        start, end = k * per_cycle, (k + 1) * per_cycle
        drawn, work = electrical[end] - electrical[start], positive[end] - positive[start]
        assert (drawn >= work).all() and (work > 0).all(), k
        hand = by_hand(plant, traj, slice(start + 1, end + 1))
        assert (np.abs(work - hand.positive_work) <= hand.stagger).all(), k
        assert (hand.drawn >= hand.signed).all() and (hand.drawn > 1.05 * hand.signed).any()  # regeneration
        assert np.abs(hand.signed - hand.work - hand.copper).max() <= hand.stagger.max(), k
        assert (drawn - hand.work >= hand.copper - hand.stagger).all(), k


def test_the_analytic_plants_steady_block_has_no_energy_and_says_why():
    """The analytic plant prescribes its joints' motion and models no motor: its steady block gives the speed
    and distance, and no energy figures, with the reason; the twin's gives them."""
    params = config.load(dotted={"gait.cycles": CYCLES, "gait.period_s": PERIOD_S})
    steady = run_gait(config.apply(params, dotted={"gait.plant": "analytic"}))[0]["steady"]
    assert steady is not None
    assert steady["electrical_energy_j"] is None
    assert steady["cost_of_transport"] is None and steady["mechanical_cost_of_transport"] is None
    assert steady["energy_reason"] == energy_reason("analytic")
    assert "analytic plant" in steady["energy_reason"] and "twin" in steady["energy_reason"]
    assert steady["distance_m"] > 0 and steady["speed_mps"] > 0
    twin = run_gait(config.apply(params, dotted={"gait.plant": "twin"}))[0]["steady"]
    assert twin is not None and twin["energy_reason"] is None and energy_reason("twin") is None
    assert (
        twin["cost_of_transport"] is not None and twin["cost_of_transport"] > twin["mechanical_cost_of_transport"] > 0
    )


def test_no_headway_has_no_cost_of_transport_and_says_why():
    rows = [{"dx_m": 0.0, "dy_m": 0.0, "dtheta_rad": 0.1, "y_peak_to_peak_m": 0.01}] * 2
    moved = transport(rows, 2.0, 0.2, (0.5, 0.3), None)
    assert moved["distance_m"] == 0.0 and moved["speed_mps"] == 0.0 and moved["electrical_energy_j"] == 0.5
    assert moved["cost_of_transport"] is None and moved["mechanical_cost_of_transport"] is None
    assert moved["energy_reason"] == NO_HEADWAY
    rows = [{"dx_m": 0.3, "dy_m": -0.4, "dtheta_rad": 0.1, "y_peak_to_peak_m": 0.01}] * 3  # steady: the last 2
    moved = transport(rows, 2.0, 0.2, (0.5, 0.3), None)
    assert moved["distance_m"] == pytest.approx(1.0) and moved["speed_mps"] == pytest.approx(0.25)
    assert moved["cost_of_transport"] == pytest.approx(0.5 / (0.2 * 9.80665 * 1.0))
    assert moved["mechanical_cost_of_transport"] == pytest.approx(0.3 / (0.2 * 9.80665 * 1.0))
