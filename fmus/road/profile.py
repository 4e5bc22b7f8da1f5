"""Random road profiles of several parallel wheel tracks by spectral representation.

This file owns the generator: the pinned random phases, the coherence model between tracks,
the two ways of building the frequency components (midpoint frequencies for the direct sum
of cosines, the paper's eq. 22, and the FFT grid for long profiles), their evaluation (direct
sum anywhere, FFT on a uniform grid) and the tyre-patch average.

Every track i is

    r_i(x) = Re sum_k C_ik exp(i 2 pi n_k x),   C_ik = A_k sum_j L_ij(n_k) exp(i theta_jk),

with A_k = sqrt(2 phi(n_k) dn_k), theta_jk independent and uniform on [0, 2 pi), and L(n) the
lower Cholesky factor of the T x T coherence matrix G_ij(n) = gamma(n, |y_i - y_j|). For one
track (L = 1) this is eq. 22 of the paper. Then E[r_i r_l] at frequency n_k is
A_k^2 G_il(n_k) / 2: every track has the PSD phi, and the cross-spectrum between two tracks is
gamma phi, real (no phase lag), so their magnitude-squared coherence is gamma^2.

Coherence model ("isotropic", the default): the road surface is a homogeneous isotropic random
field whose profile along any line has the PSD phi(n) ~ n^-w (Dodds and Robson 1973; Kamash and
Robson 1978). Its 2-D spectrum is then ~ kappa^-(w+1), and integrating it across the lateral
wavenumber m gives, for two lines a distance b apart (derivation in docs/road.md),

    gamma(n, b) = 2 / Gamma(nu) (pi n b)^nu K_nu(2 pi n b),   nu = w / 2,

which for w = 2 is gamma = 2 pi n b K_1(2 pi n b). Other models: "independent" (gamma = 0 for
b > 0) and "identical" (gamma = 1, both tracks the same).

Reproducibility: phases come from numpy's PCG64 bit generator seeded with the integer seed
(through numpy's SeedSequence, a fixed algorithm), turned into doubles here from the raw 64-bit
outputs, so no numpy sampling method whose algorithm may change between versions is involved.
Track 0 draws the first K phases, track 1 the next K, and so on: track 0 is the same profile
whatever the number of tracks or the coherence model.

Units: x and y in m, n in cycle/m, r in m, dr/dx dimensionless.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import special

from fmus.road.psd import PowerLawPSD

COHERENCE_MODELS = ("isotropic", "independent", "identical")

#: Largest block of the direct cosine sum held in memory at once (elements).
_BLOCK = 4_000_000


def check_seed(seed: int) -> int:
    """The seed as a Python int; ValueError unless it is an integer in [0, 2^63)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"Road: seed = {seed!r} must be an integer")
    if not 0 <= int(seed) < 2**63:
        raise ValueError(f"Road: seed = {seed!r} must be in [0, 2^63)")
    return int(seed)


def uniform01(seed: int, size: int) -> np.ndarray:
    """``size`` doubles uniform on [0, 1) from PCG64(seed): the top 53 bits of each output.

    Pinned to the PCG64 algorithm and SeedSequence, both fixed by numpy's stream-compatibility
    policy, so the same seed gives the same numbers on every machine and numpy version.
    """
    raw = np.random.PCG64(check_seed(seed)).random_raw(int(size))
    return (raw >> np.uint64(11)).astype(np.float64) * 2.0**-53


def coherence(
    n: np.ndarray | float, separation: float, model: str = "isotropic", w: float = 2.0
) -> np.ndarray:
    """Coherence gamma(n, b) between the elevations of two parallel lines b apart.

    Parameters
    ----------
    n : array_like
        Spatial frequency, cycle/m (>= 0).
    separation : float
        Lateral distance b between the lines, m (>= 0).
    model : {"isotropic", "independent", "identical"}
        See the module docstring.
    w : float
        Waviness exponent of the PSD (the isotropic model depends on it).

    Returns
    -------
    ndarray
        gamma in [0, 1]: the cross-spectrum over the PSD (real, zero phase). The
        magnitude-squared coherence that a spectral estimator returns is gamma**2.
    """
    n = np.asarray(n, dtype=float)
    b = abs(float(separation))
    if model not in COHERENCE_MODELS:
        raise ValueError(f"Road: coherence model = {model!r} must be one of {COHERENCE_MODELS}")
    if b == 0.0 or model == "identical":
        return np.ones_like(n)
    if model == "independent":
        return np.zeros_like(n)
    nu = 0.5 * w
    x = 2.0 * math.pi * n * b
    safe = np.where(x > 0, x, 1.0)
    # kv underflows to 0 for large x, which is the right limit; x -> 0 tends to 1.
    g = 2.0 / special.gamma(nu) * (0.5 * safe) ** nu * special.kv(nu, safe)
    return np.where(x > 0, np.clip(g, 0.0, 1.0), 1.0)


def _cholesky_psd(g: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a stack (K, T, T) of coherence matrices.

    Pivots that round-off makes slightly negative (nearly identical tracks at long wavelength,
    or the "identical" model) are set to zero instead of failing, so rows keep unit norm to
    round-off and a degenerate track copies the tracks it is fully coherent with.
    """
    k, t, _ = g.shape
    low = np.zeros_like(g)
    for j in range(t):
        pivot = g[:, j, j] - np.sum(low[:, j, :j] ** 2, axis=1)
        d = np.sqrt(np.clip(pivot, 0.0, None))
        low[:, j, j] = d
        ok = d > 1e-12
        for i in range(j + 1, t):
            v = g[:, i, j] - np.sum(low[:, i, :j] * low[:, j, :j], axis=1)
            low[:, i, j] = np.where(ok, v / np.where(ok, d, 1.0), 0.0)
    return low


@dataclass(frozen=True)
class Components:
    """Frequency components of T tracks: r_i(x) = Re sum_k coef[i, k] exp(i 2 pi n[k] x).

    Attributes
    ----------
    n : ndarray (K,)
        Spatial frequencies, cycle/m.
    coef : ndarray (T, K), complex
        Complex amplitudes, m. |coef[0, k]| = A_k = sqrt(2 phi(n_k) dn_k).
    period : float or None
        If the frequencies are the multiples k / period of an FFT grid, that period (m);
        ``fft_index`` then holds the integers k. None for other frequency sets.
    fft_index : ndarray (K,) of int or None
    """

    n: np.ndarray
    coef: np.ndarray
    period: float | None = None
    fft_index: np.ndarray | None = None

    @property
    def n_tracks(self) -> int:
        return self.coef.shape[0]

    def patch_averaged(self, length: float) -> Components:
        """Components of the profile averaged over a tyre patch [x - l/2, x + l/2].

        The moving average of exp(i 2 pi n x) over a length l is that wave times
        sin(pi n l) / (pi n l) = numpy.sinc(n l): exact, no discretisation.
        """
        if not math.isfinite(length) or length < 0:
            raise ValueError(f"Road: patch_length = {length!r} m must be finite and >= 0")
        if length == 0:
            return self
        return replace(self, coef=self.coef * np.sinc(self.n * length))

    def derivative(self) -> Components:
        """Components of dr/dx: each wave times i 2 pi n."""
        return replace(self, coef=self.coef * (2j * math.pi * self.n))

    def evaluate(self, x: np.ndarray | float) -> np.ndarray:
        """Direct sum of the cosines at any x (m): array (T, len(x)), elevation in m."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.empty((self.n_tracks, x.size))
        step = max(1, _BLOCK // max(1, self.n.size))
        amp = np.abs(self.coef)
        ph = np.angle(self.coef)
        for a in range(0, x.size, step):
            arg = 2.0 * math.pi * np.outer(x[a : a + step], self.n)  # (block, K)
            for i in range(self.n_tracks):
                out[i, a : a + step] = np.cos(arg + ph[i]) @ amp[i]
        return out

    def on_grid(self, x0: float, dx: float, n_points: int) -> np.ndarray:
        """The sum on x_j = x0 + j dx, j < n_points, by one inverse FFT per track; (T, N).

        Requires FFT-grid components whose period is a whole number of grid steps at least
        n_points long: the result then equals ``evaluate`` to round-off.
        """
        if self.period is None or self.fft_index is None:
            raise ValueError("Road: on_grid needs FFT-grid components (use fft_components)")
        m = int(round(self.period / dx))
        if abs(m * dx - self.period) > 1e-9 * self.period or m < n_points:
            raise ValueError(
                f"Road: FFT period {self.period!r} m is not a whole number >= {n_points} "
                f"of grid steps dx = {dx!r} m"
            )
        # Shift to the grid origin, then sum_k c_k exp(i 2 pi k j / m) is m * ifft.
        shifted = self.coef * np.exp(2j * math.pi * self.n * x0)
        spectrum = np.zeros((self.n_tracks, m), dtype=complex)
        spectrum[:, self.fft_index] = shifted
        return (np.fft.ifft(spectrum, axis=1).real * m)[:, :n_points]


def _assemble(
    psd: PowerLawPSD,
    n: np.ndarray,
    power: np.ndarray,
    theta: np.ndarray,
    track_y: np.ndarray,
    model: str,
) -> np.ndarray:
    """coef (T, K) from frequencies, their powers (m^2), phases (T, K) and coherence model."""
    amp = np.sqrt(2.0 * power)
    low = _coherence_factor(n.tobytes(), track_y.tobytes(), model, psd.w)  # (K, T, T)
    waves = np.exp(1j * theta)  # (T, K)
    mixed = np.einsum("kij,jk->ik", low, waves)
    return amp[None, :] * mixed


@functools.lru_cache(maxsize=8)
def _coherence_factor(n_bytes: bytes, track_bytes: bytes, model: str, w: float) -> np.ndarray:
    """The lower Cholesky factors (K, T, T) of the tracks' coherence matrices at the
    frequencies n (their float64 bytes), read-only: one road's levels and seeds share them,
    so a study computes them once per process."""
    n, track_y = np.frombuffer(n_bytes), np.frombuffer(track_bytes)
    t = track_y.size
    g = np.empty((n.size, t, t))
    for i in range(t):
        for j in range(t):
            g[:, i, j] = coherence(n, track_y[i] - track_y[j], model, w)
    low = _cholesky_psd(g)
    low.setflags(write=False)
    return low


def _check_tracks(track_y: np.ndarray | list[float] | float, model: str) -> np.ndarray:
    y = np.atleast_1d(np.asarray(track_y, dtype=float))
    if y.ndim != 1 or y.size == 0 or not np.all(np.isfinite(y)):
        raise ValueError(f"Road: track positions y = {track_y!r} m must be finite numbers")
    if model not in COHERENCE_MODELS:
        raise ValueError(f"Road: coherence model = {model!r} must be one of {COHERENCE_MODELS}")
    return y


def fft_components(
    psd: PowerLawPSD,
    seed: int,
    period: float,
    track_y: np.ndarray | list[float] | float = 0.0,
    model: str = "isotropic",
) -> Components:
    """Components on the FFT grid n_k = k / period whose bins overlap [n1, n2].

    The amplitude of component k is sqrt(2 P_k), P_k the exact integral of phi over its
    frequency bin (clipped to [n1, n2]); inside the band P_k = phi(n_k) dn (1 + O(dn/n)^2).

    Parameters
    ----------
    psd : PowerLawPSD
        Target one-sided PSD.
    seed : int
        Seed of the phases.
    period : float
        Period of the profile, m; choose it at least as long as the road so that the profile
        does not repeat on it. The frequency step is 1 / period.
    track_y : array_like
        Lateral positions of the T tracks, m (the first one draws the first phases).
    model : str
        Coherence model between tracks.
    """
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"Road: FFT period = {period!r} m must be > 0")
    y = _check_tracks(track_y, model)
    # Every k whose bin [k - 1/2, k + 1/2] / period overlaps [n1, n2]; k = 0 (a constant) never.
    k = np.arange(max(1, math.floor(psd.n1 * period + 0.5)), math.ceil(psd.n2 * period - 0.5) + 1)
    if k.size == 0:
        raise ValueError(
            f"Road: no FFT frequency k/{period:g} m in [n1, n2] = [{psd.n1}, {psd.n2}] cycle/m"
        )
    n = k / period
    theta = 2.0 * math.pi * uniform01(seed, y.size * n.size).reshape(y.size, n.size)
    # Each component carries the exact power of its bin [n_k - dn/2, n_k + dn/2] within the
    # band, so the variance is the closed form exactly (phi(n_k) dn would overshoot by about
    # dn / (2 n1) from the half bins beyond the cut-offs: 2 % for a 2.4 km road).
    half = 0.5 / period
    coef = _assemble(psd, n, psd.band_power(n - half, n + half), theta, y, model)
    return Components(n=n, coef=coef, period=float(period), fft_index=k.astype(np.int64))


def midpoint_components(
    psd: PowerLawPSD,
    seed: int,
    n_freq: int,
    track_y: np.ndarray | list[float] | float = 0.0,
    model: str = "isotropic",
    jitter: bool = False,
) -> Components:
    """Components at n_k = n1 + (k - 1/2) dn, dn = (n2 - n1) / n_freq: eq. 22 of the paper.

    Amplitudes sqrt(2 phi(n_k) dn) as printed. With ``jitter`` each frequency moves uniformly
    within its own bin (drawn after the phases), which removes the period 2/dn that equally
    spaced frequencies would give and makes the expected variance the exact integral.
    """
    if isinstance(n_freq, bool) or not isinstance(n_freq, int | np.integer) or n_freq < 1:
        raise ValueError(f"Road: n_freq = {n_freq!r} must be an integer >= 1")
    y = _check_tracks(track_y, model)
    dn = (psd.n2 - psd.n1) / n_freq
    draws = uniform01(seed, y.size * n_freq + (n_freq if jitter else 0))
    theta = 2.0 * math.pi * draws[: y.size * n_freq].reshape(y.size, n_freq)
    offset = draws[y.size * n_freq :] if jitter else 0.5
    n = psd.n1 + (np.arange(n_freq) + offset) * dn
    coef = _assemble(psd, n, psd(n) * dn, theta, y, model)
    return Components(n=n, coef=coef)


def next_smooth(n: int) -> int:
    """Smallest integer >= n whose only prime factors are 2, 3 and 5 (a fast FFT length).

    Written out rather than taken from an FFT library, whose choice may change between
    versions: the period fixes the frequencies, hence the profile of a seed.
    """
    best = 1 << max(0, (n - 1).bit_length())
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def fft_period(x_min: float, x_max: float, dx: float) -> tuple[int, float]:
    """Grid size N covering [x_min, x_max] at step dx, and an FFT period m dx >= N dx (m)."""
    n_points = int(math.ceil((x_max - x_min) / dx - 1e-9)) + 1
    return n_points, next_smooth(n_points) * dx
