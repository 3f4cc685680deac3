import numpy as np
import pytest


def band_limited_field(shape, max_mode, seed):
    """A random real field whose Fourier modes satisfy |alpha_i| <= max_mode."""
    rng = np.random.default_rng(seed)
    F = np.fft.fftn(rng.standard_normal(shape))
    for axis, n in enumerate(shape):
        alpha = np.rint(np.fft.fftfreq(n, d=1.0 / n)).astype(int)
        keep = np.abs(alpha) <= max_mode
        idx = [slice(None)] * len(shape)
        idx[axis] = ~keep
        F[tuple(idx)] = 0.0
    return np.fft.ifftn(F).real


@pytest.fixture
def random_field():
    return band_limited_field


def pytest_terminal_summary(terminalreporter):
    """The count table of the API robustness cases (issue 28), when they ran."""
    import sys
    module = sys.modules.get("test_api_robustness")
    if module is None or not module.OUTCOMES:
        return
    from api_cases import table
    terminalreporter.write_sep("-", "API robustness: outcome of each bad or edge input")
    terminalreporter.write_line(table(module.OUTCOMES))
