"""The verification studies of the scheme against exact references (issue items 4(a)-(d)).

Each study is a pure function returning its numbers; the tests assert them and
``python -m sim.verification`` prints them:

* :func:`frequency_study` -- 4(a): the first three natural frequencies of the undamped
  free string measured from simulations (zero crossings of the modal coordinate of a
  run started in the exact mode shape) against the roots of the exact frequency
  equation (:func:`sim.reference.natural_frequencies`), for dz halving at a fixed
  Courant number, and the observed orders;
* :func:`energy_study` -- 4(b): the residual of the discrete energy identity;
* :func:`manufactured_study` -- 4(c): p = sin(1.3 z) cos(2.1 t) with the matching load;
* :func:`modal_crosscheck` -- 4(d): finite differences against the modal Galerkin model.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np

from stabcheck.model.params import PAPER_GAINS, PAPER_PLANT, Gains, Plant

from .monitors import energy_balance
from .reference import ModalModel, mode_shape, mode_wavenumbers
from .run import DistributedLoad, Disturbance, simulate

__all__ = ["observed_orders", "frequency_study", "FrequencyStudy", "energy_study", "EnergyStudy",
           "manufactured_study", "ManufacturedStudy", "modal_crosscheck", "CrossCheck"]

DZ_LADDER = (0.1, 0.05, 0.025, 0.0125)


def observed_orders(errors: list[float] | tuple[float, ...]) -> tuple[float, ...]:
    """log2 of the ratios of successive errors (the grid halves between them)."""
    return tuple(math.log2(errors[i] / errors[i + 1]) for i in range(len(errors) - 1))


@dataclass(frozen=True)
class FrequencyStudy:
    dz: tuple[float, ...]
    exact: tuple[float, ...]                       # rad/s
    measured: tuple[tuple[float, ...], ...]        # [mode][dz]
    relative_errors: tuple[tuple[float, ...], ...]

    def orders(self, mode: int) -> tuple[float, ...]:
        return observed_orders(self.relative_errors[mode])


def _wave_speed(plant: Plant) -> float:
    pf = plant.as_floats()
    return math.sqrt(pf["T"] / pf["m"])


def measured_frequency(plant: Plant, beta: float, dz: float, courant: float = 0.5, periods: int = 6) -> float:
    """omega of the mode sin(beta z) measured from an undamped free run started in it."""
    pf = plant.as_floats()
    speed = _wave_speed(plant)
    omega = beta * speed
    dt = courant * dz / speed
    t_end = math.ceil(periods * 2 * math.pi / omega / dt) * dt
    tr = simulate(plant, PAPER_GAINS, free=True, p0=mode_shape(beta), disturbance=Disturbance.none(),
                  t_end=t_end, dt=dt, dz=dz, store_every=1)
    mass = tr.grid.weights * pf["m"]
    mass[-1] += pf["M"]
    q = tr.p @ (mass * np.sin(beta * tr.z))
    idx = np.nonzero(np.sign(q[1:]) * np.sign(q[:-1]) < 0)[0]
    crossings = tr.t[idx] - q[idx] * (tr.t[idx + 1] - tr.t[idx]) / (q[idx + 1] - q[idx])
    return math.pi * (crossings.size - 1) / (crossings[-1] - crossings[0])


def frequency_study(plant: Plant = PAPER_PLANT, modes: int = 3, dz: tuple[float, ...] = DZ_LADDER) -> FrequencyStudy:
    """4(a) on the undamped (c = 0), undisturbed string of ``plant``."""
    undamped = plant.replace(c=0, D=0)
    pf = undamped.as_floats()
    betas = mode_wavenumbers(modes, pf["s"], pf["m"], pf["M"])
    exact = tuple(float(b * _wave_speed(undamped)) for b in betas)
    measured = tuple(tuple(measured_frequency(undamped, float(b), h) for h in dz) for b in betas)
    errors = tuple(tuple(abs(w - exact[k]) / exact[k] for w in measured[k]) for k in range(modes))
    return FrequencyStudy(tuple(dz), exact, measured, errors)


@dataclass(frozen=True)
class EnergyStudy:
    free: bool
    steps: int
    initial_energy: float
    damping_work: float
    input_work: float
    disturbance_work: float
    max_abs_residual: float
    relative_residual: float


def energy_study(free: bool, plant: Plant = PAPER_PLANT, gains: Gains = PAPER_GAINS, t_end: float = 2.0,
                 dt: float = 1e-3) -> EnergyStudy:
    """4(b): E(t) - E(0) = damping work + work of u + work of d, with the paper's p0 and d."""
    tr = simulate(plant, gains, free=free, t_end=t_end, dt=dt, store_every=1)
    bal = energy_balance(tr, plant)
    return EnergyStudy(free, int(round(t_end / dt)), float(bal.energy[0]), float(bal.damping_work[-1]),
                       float(bal.input_work[-1]), float(bal.disturbance_work[-1]), bal.max_abs_residual,
                       bal.relative_residual)


@dataclass(frozen=True)
class ManufacturedStudy:
    dz: tuple[float, ...]
    max_errors: tuple[float, ...]

    @property
    def orders(self) -> tuple[float, ...]:
        return observed_orders(self.max_errors)


def manufactured_study(plant: Plant = PAPER_PLANT, a: float = 1.3, b: float = 2.1, t_end: float = 2.0,
                       dz: tuple[float, ...] = DZ_LADDER, courant: float = 0.5) -> ManufacturedStudy:
    """4(c): p = sin(a z) cos(b t); load f = sin(a z) [(T a^2 - m b^2) cos bt - c b sin bt] on (1),
    tip force d = (T a cos(a s) - M b^2 sin(a s)) cos bt on (3).  Max error over all nodes and levels."""
    pf = plant.as_floats()
    m, c, T, M, s = pf["m"], pf["c"], pf["T"], pf["M"], pf["s"]
    tip = -M * b**2 * math.sin(a * s) + T * a * math.cos(a * s)
    dist = Disturbance(lambda t: tip * np.cos(b * np.asarray(t)), abs(tip), "manufactured tip force")
    load = DistributedLoad(
        (lambda z: np.sin(a * np.asarray(z)),),
        (lambda t: (T * a**2 - m * b**2) * np.cos(b * np.asarray(t)) - c * b * np.sin(b * np.asarray(t)),))
    errors = []
    for h in dz:
        dt = courant * h / _wave_speed(plant)
        tr = simulate(plant, PAPER_GAINS, free=True, p0=lambda z: np.sin(a * z), disturbance=dist, source=load,
                      t_end=round(t_end / dt) * dt, dt=dt, dz=h, store_every=1)
        exact = np.sin(a * tr.z)[None, :] * np.cos(b * tr.t)[:, None]
        errors.append(float(np.abs(tr.p - exact).max()))
    return ManufacturedStudy(tuple(dz), tuple(errors))


@dataclass(frozen=True)
class CrossCheck:
    dz: tuple[float, ...]
    max_differences: tuple[float, ...]
    modes: int
    modal_truncation: float          # |20-mode - 30-mode| on the first 2 s

    @property
    def orders(self) -> tuple[float, ...]:
        return observed_orders(self.max_differences)


def modal_crosscheck(plant: Plant = PAPER_PLANT, t_end: float = 10.0, dz: tuple[float, ...] = (0.1, 0.05),
                     modes: int = 20) -> CrossCheck:
    """4(d): free damped string, p(z,0) = 0.1 z, d = 0.1 sin 2t: max |p_FD(s,t) - p_modal(s,t)| over [0, t_end]."""
    pf = plant.as_floats()
    times = np.arange(0, t_end + 1e-9, 0.01)
    p0 = lambda z: 0.1 * np.asarray(z)
    d = lambda t: 0.1 * np.sin(2 * t)
    reference = ModalModel(pf["s"], pf["c"], pf["m"], pf["T"], pf["M"], modes=modes).simulate(p0, None, d, times)
    richer = ModalModel(pf["s"], pf["c"], pf["m"], pf["T"], pf["M"], modes=modes + 10).simulate(p0, None, d,
                                                                                               times[:201])
    truncation = float(np.abs(richer - reference[:201]).max())
    diffs = []
    for h in dz:
        tr = simulate(plant, PAPER_GAINS, free=True, t_end=t_end, dz=h, store_every=100)
        if tr.t.size != times.size or not np.allclose(tr.t, times, atol=1e-9):
            raise RuntimeError("stored instants do not match the reference's")
        diffs.append(float(np.abs(tr.boundary_deflection - reference).max()))
    return CrossCheck(tuple(dz), tuple(diffs), modes, truncation)


def main() -> int:
    fs = frequency_study()
    print("4(a) natural frequencies of the undamped free string (Courant number 0.5)")
    for k in range(len(fs.exact)):
        print(f"  mode {k + 1}: exact omega = {fs.exact[k]:.8f} rad/s")
        for h, w, e in zip(fs.dz, fs.measured[k], fs.relative_errors[k], strict=False):
            print(f"    dz = {h:<7g} measured {w:.8f}  relative error {e:.3e}")
        print(f"    observed orders: {', '.join(f'{q:.3f}' for q in fs.orders(k))}")
    print("4(b) discrete energy balance (dt = 1e-3, 2000 steps, paper's p0 and d)")
    for free in (True, False):
        es = energy_study(free)
        print(f"  {'free' if free else 'closed loop'}: E(0) = {es.initial_energy:.6g}, damping work "
              f"{es.damping_work:.4g}, input work {es.input_work:.4g}, disturbance work {es.disturbance_work:.4g}, "
              f"max |residual| = {es.max_abs_residual:.2e} (relative {es.relative_residual:.2e})")
    ms = manufactured_study()
    print("4(c) manufactured solution p = sin(1.3 z) cos(2.1 t), t in [0, 2]")
    print("  dz: " + ", ".join(f"{h:g}" for h in ms.dz))
    print("  max error: " + ", ".join(f"{e:.3e}" for e in ms.max_errors))
    print("  observed orders: " + ", ".join(f"{q:.3f}" for q in ms.orders))
    cc = modal_crosscheck()
    print(f"4(d) FD vs modal Galerkin ({cc.modes} modes; truncation {cc.modal_truncation:.1e}), p(s,t) on [0, 10] s")
    print("  dz: " + ", ".join(f"{h:g}" for h in cc.dz) + "; max difference: "
          + ", ".join(f"{e:.3e}" for e in cc.max_differences) + "; observed order: "
          + ", ".join(f"{q:.3f}" for q in cc.orders))
    return 0


if __name__ == "__main__":
    sys.exit(main())
