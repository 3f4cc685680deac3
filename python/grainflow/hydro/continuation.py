"""Continuation in the potential's amplitude: the homotopy lam W, lam -> 1, that the
Newton solve falls back to. It is handed its Newton solver (no import of `newton`, which
imports this module); the scan along W0 is `hydro.scan`."""

from __future__ import annotations

import math


class AmplitudeStages:
    """stage(lam, start) -> (y, converged, reason): Newton on the LogForm `stage_form(lam)`
    of lam W, from `start` (None: that stage's own barometric start); its iterations are
    reported to `monitor` and its counts added to `totals` (the full problem's LogForm)."""

    def __init__(self, stage_form, monitor, *, totals, tol: float, maxiter: int, tau0: float, newton_ptc):
        self.stage_form, self.monitor, self.totals = stage_form, monitor, totals
        self.tol, self.maxiter, self.tau0 = tol, maxiter, tau0
        self.newton_ptc = newton_ptc

    def __call__(self, lam: float, start):
        newton_ptc = self.newton_ptc
        stage, barometric = self.stage_form(lam)
        if start is None:
            start = stage.pack(barometric)
        out = newton_ptc(stage, start, tol=self.tol, maxiter=self.maxiter, tau=self.tau0, on_iteration=self.monitor)
        self.totals.krylov_iterations += stage.krylov_iterations
        self.totals.evaluations += stage.evaluations
        return out


#: the progress test starts after this many seconds of continuation
PROGRESS_GRACE = 10.0


def continue_in_amplitude(stage_solve, first=0.5, growth=1.5, smallest=1.0 / 64, *,
                          time_left: float | None = None):
    """Homotopy in the potential's amplitude: solve for lam W with lam -> 1, each stage
    from the last converged state (None: the stage's own barometric start); the step in
    lam grows by `growth` after a success and halves after a failure, down to `smallest`.
    stage_solve(lam, start) -> (y, converged, reason). Returns (y, lam reached, the lams
    solved, the last failure's reason).

    Progress test (`time_left`: the seconds the caller's budget has left): after
    PROGRESS_GRACE seconds, if the rate reached so far (lam per second, the easy part of the
    ramp) would need more than the time left to reach lam = 1 (or nothing has converged in a
    quarter of it), stop now and say so rather than spend the budget on a ramp that cannot
    finish."""
    import time

    started = time.perf_counter()
    lam_done, y_done, dlam, stages, last = 0.0, None, first, [], ""
    while lam_done < 1.0 and dlam >= smallest:
        lam = min(1.0, lam_done + dlam)
        y_try, ok, why = stage_solve(lam, y_done)
        if ok:
            lam_done, y_done, dlam = lam, y_try, dlam * growth
            stages.append(lam)
        else:
            dlam /= 2
            last = why
        elapsed = time.perf_counter() - started
        if time_left is not None and lam_done < 1.0 and elapsed > PROGRESS_GRACE:
            # nothing converged yet: give the first stage a quarter of the budget
            needed = (math.inf if elapsed > 0.25 * time_left else 0.0) if lam_done == 0 \
                else elapsed * (1.0 - lam_done) / lam_done
            if needed > time_left - elapsed:
                last = (f"{why or last}; progress test: {lam_done:.3g} of W in {elapsed:.3g} s, so ~{needed:.3g} s "
                        f"more at best, beyond the {max(time_left - elapsed, 0):.3g} s left of the time budget")
                break
    return y_done, lam_done, stages, last
