r"""Excitation signals and harmonic filters for identifying periodic (rotor) systems.

Brillante et al. 2016, Sec. 3.1: the blades are excited by "a random voltage with an amplitude of 40 V
filtered above 6/rev", and the outputs are "filtered before the identification to
consider only" the 3/rev and 4/rev harmonics.  Frequencies here are in *harmonics of the
period* ("/rev"): with N samples per period, h/rev is h/N cycles per sample.

* :func:`multisine` -- random-phase multisine: every frequency line of the record up to
  the cutoff, equal amplitudes, independent uniform phases.
* :func:`filtered_noise` -- Gaussian white noise low-passed by an ideal (FFT brick-wall)
  filter at the cutoff.
* :class:`HarmonicBandpass` -- sliding projection onto selected harmonics over a window
  of whole periods (a zero-phase or causal FIR band-pass).
* :func:`harmonic_coefficients` -- projection of a whole record onto selected harmonics
  (the steady periodic part, e.g. the 4/rev vibratory load).

Both excitations are scaled so that their *peak* absolute value equals ``amplitude`` (a
voltage limit); they are circular over the record (the spectrum is built on the record's
own DFT grid), so they have no start-up transient and an exact band limit.  Their lines
are spaced 1/(record periods) /rev apart, so they are *not* periodic with the rotor
period (an input that repeats every period cannot identify a periodic model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as sig

from periodic.errors import InvalidArgumentError
from periodic.validation import positive_integer as _positive_int
from periodic.validation import positive_number as _positive_float

__all__ = ["multisine", "filtered_noise", "HarmonicBandpass", "harmonic_coefficients"]




def _harmonics(harmonics, period: int) -> tuple:
    """Sorted distinct integer harmonics in [0, period/2]."""
    try:
        values = [float(h) for h in harmonics]
    except (TypeError, ValueError):
        raise InvalidArgumentError("harmonics", f"must be a sequence of integers, got {harmonics!r}") from None
    if not values or any(not v.is_integer() or v < 0 or 2 * v > period for v in values):
        raise InvalidArgumentError("harmonics", f"must be integers in [0, {period // 2}], got {harmonics!r}")
    return tuple(sorted({int(v) for v in values}))


def _excitation_args(samples, period, channels, amplitude, cutoff, rng) -> tuple:
    return (
        _positive_int("samples", samples),
        _positive_int("period", period),
        _positive_int("channels", channels),
        _positive_float("amplitude", amplitude),
        _positive_float("cutoff", cutoff),
        np.random.default_rng(rng),
    )


def _band_lines(samples: int, period: int, cutoff: float) -> int:
    """Number of positive DFT lines of a ``samples`` record at or below ``cutoff`` /rev."""
    lines = int(np.floor(cutoff * samples / period + 1e-9))
    lines = min(lines, (samples - 1) // 2)
    if lines < 1:
        raise InvalidArgumentError(
            "cutoff", f"{cutoff}/rev leaves no frequency line in {samples} samples ({samples / period:g} periods)"
        )
    return lines


def _peak_scaled(spectrum: np.ndarray, samples: int, amplitude: float) -> np.ndarray:
    x = np.fft.irfft(spectrum, n=samples, axis=0)
    return x * (amplitude / np.max(np.abs(x), axis=0))


def multisine(
    samples: int,
    period: int,
    amplitude: float,
    cutoff: float,
    *,
    channels: int = 1,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    r"""Random-phase multisine band-limited to ``cutoff`` harmonics of the period.

    .. math::

        u_t = a \sum_{l=1}^{L} \cos\!\left(\frac{2\pi l t}{S} + \varphi_l\right),
        \qquad L = \left\lfloor \frac{h_c S}{N} \right\rfloor,\quad \varphi_l \sim U[0, 2\pi),

    with S = ``samples``, N = ``period``, :math:`h_c` = ``cutoff`` (in /rev), and a
    chosen so that :math:`\max_t |u_t|` = ``amplitude`` (crest factor about 3--4, so the
    RMS is roughly amplitude/3.5).

    Parameters
    ----------
    samples : int
        Record length (use many periods: the lines are 1/(samples/period) /rev apart).
    period : int
        Samples per period N.
    amplitude : float
        Peak value (Brillante et al. 2016: 40 V).
    cutoff : float
        Highest frequency, in harmonics of the period (Brillante et al. 2016: 6/rev).
    channels : int
        Independent input channels (independent phases).
    rng : numpy.random.Generator or int, optional
        Random generator or seed.

    Returns
    -------
    ndarray, shape (samples, channels)
    """
    samples, period, channels, amplitude, cutoff, rng = _excitation_args(
        samples, period, channels, amplitude, cutoff, rng
    )
    lines = _band_lines(samples, period, cutoff)
    spectrum = np.zeros((samples // 2 + 1, channels), dtype=complex)
    spectrum[1 : lines + 1] = np.exp(2j * np.pi * rng.random((lines, channels)))
    return _peak_scaled(spectrum, samples, amplitude)


def filtered_noise(
    samples: int,
    period: int,
    amplitude: float,
    cutoff: float,
    *,
    channels: int = 1,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    r"""Gaussian white noise low-passed at ``cutoff`` harmonics of the period.

    The filter is ideal and circular: the DFT of a white Gaussian record is set to zero
    above :math:`h_c/N` cycles per sample (and at DC), then the signal is scaled to the
    peak ``amplitude``.  Unlike :func:`multisine` the line amplitudes are random
    (Rayleigh), so the signal is Gaussian; the band limit is exact and there is no filter
    transient.  Parameters and return value as for :func:`multisine`.
    """
    samples, period, channels, amplitude, cutoff, rng = _excitation_args(
        samples, period, channels, amplitude, cutoff, rng
    )
    lines = _band_lines(samples, period, cutoff)
    spectrum = np.fft.rfft(rng.standard_normal((samples, channels)), axis=0)
    spectrum[0] = 0.0
    spectrum[lines + 1 :] = 0.0
    return _peak_scaled(spectrum, samples, amplitude)


@dataclass(frozen=True)
class HarmonicBandpass:
    r"""Sliding projection onto selected harmonics of the period (an FIR band-pass).

    At every sample t the signal is projected, by least squares over a window of
    ``periods`` whole periods, onto :math:`\cos(2\pi h t/N), \sin(2\pi h t/N)` for the
    selected harmonics h, and the fit is evaluated at t.  Over whole periods the harmonics
    are orthogonal, so this is the FIR filter

    .. math::

        \hat y_t = \sum_{\tau} g_\tau\, y_{t-\tau}, \qquad
        g_\tau = \frac{w_\tau}{PN} \sum_{h} c_h \cos\frac{2\pi h\tau}{N},

    with P = ``periods``, :math:`c_0 = 1`, :math:`c_{N/2} = 1`, :math:`c_h = 2`
    otherwise, and the window :math:`\tau \in [-PN/2, PN/2]` (centered, zero phase) or
    :math:`\tau \in [0, PN]` (causal), trapezoidal weights :math:`w_\tau` (1/2 at both
    ends, so the window spans exactly P periods).  Its response at f /rev is

    .. math::

        H(f) = \sum_\tau g_\tau e^{-2\pi i f\tau/N},

    equal to 1 at the selected harmonics and 0 at every other integer harmonic (exact
    for the centered and for the causal window: a pure harmonic is fitted exactly
    wherever it is evaluated), with a main lobe of half-width 1/P /rev around each
    selected harmonic.  The centered response is real (zero phase).  The causal window
    delays the slowly varying envelope of each harmonic by PN/2 samples: near a selected
    h, :math:`H_{\text{causal}}(h+\delta) = e^{-i\pi P\delta} H_{\text{centered}}(h+\delta)`.

    Transients: the ``PN/2`` samples at each end (centered) or the first ``PN`` samples
    (causal) are computed with part of the window outside the record (treated as zero)
    and are not a band-pass of the signal; :attr:`transient` gives these counts and
    :meth:`valid` the slice of clean samples.

    Filtering the outputs before identification (Brillante et al. 2016) makes the identified model
    that of the system followed by this filter; the centered filter is non-causal (its
    output leads the input by up to PN/2 samples), which a causal state-space model only
    approximates, and both windows add dynamics of length PN.  Use it, as the paper does,
    to focus a low-order model on the harmonics of interest, and judge the model on
    filtered validation data.

    Parameters
    ----------
    period : int
        Samples per period N.
    harmonics : tuple of int
        Harmonics to keep, 0 <= h <= N/2 (Brillante et al. 2016: (3, 4)).
    periods : int
        Window length in periods P (default 1).
    causal : bool
        Trailing (causal) instead of centered (zero-phase) window.
    """

    period: int
    harmonics: tuple
    periods: int = 1
    causal: bool = False

    def __post_init__(self):
        _positive_int("period", self.period)
        _positive_int("periods", self.periods)
        object.__setattr__(self, "harmonics", _harmonics(self.harmonics, self.period))
        if not self.causal and self._span % 2:
            raise InvalidArgumentError("periods", "a centered window needs periods * period even (use causal=True)")

    @property
    def _span(self) -> int:
        return self.periods * self.period

    @property
    def _lags(self) -> np.ndarray:
        return np.arange(self._span + 1) - (0 if self.causal else self._span // 2)

    @property
    def taps(self) -> np.ndarray:
        r"""FIR coefficients :math:`g_\tau` for the lags of the window, in increasing order."""
        span = self._span
        weights = np.ones(span + 1)
        weights[[0, -1]] = 0.5
        c = np.array([1.0 if h == 0 or 2 * h == self.period else 2.0 for h in self.harmonics])
        cosines = np.cos(2 * np.pi * np.outer(self.harmonics, self._lags) / self.period)
        return weights / span * (c @ cosines)

    @property
    def transient(self) -> tuple[int, int]:
        """Samples at the (start, end) of a record whose window leaves the record."""
        return (self._span, 0) if self.causal else (self._span // 2, self._span // 2)

    def valid(self, samples: int) -> slice:
        """The samples of a record of length ``samples`` unaffected by the edges."""
        head, tail = self.transient
        return slice(head, max(head, samples - tail))

    def response(self, frequency) -> np.ndarray:
        """Complex frequency response at ``frequency`` (in /rev, array-like)."""
        f = np.asarray(frequency, dtype=float)
        return np.exp(-2j * np.pi * np.multiply.outer(f, self._lags) / self.period) @ self.taps

    def apply(self, y) -> np.ndarray:
        """Filter a record, shape (samples,) or (samples, channels); same shape out."""
        arr = np.asarray(y, dtype=float)
        if arr.ndim not in (1, 2) or arr.shape[0] == 0:
            raise InvalidArgumentError("y", f"must have shape (samples,) or (samples, channels), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InvalidArgumentError("y", "contains NaN or inf")
        g = self.taps
        col = arr[:, None] if arr.ndim == 1 else arr
        full = sig.fftconvolve(col, g[:, None], axes=0)
        start = 0 if self.causal else self._span // 2
        out = full[start : start + col.shape[0]]
        return out[:, 0] if arr.ndim == 1 else out


def harmonic_coefficients(y, period: int, harmonics, *, phase: int = 0) -> np.ndarray:
    r"""Least-squares harmonic content of a whole record.

    Fits :math:`y_t \approx \operatorname{Re}\sum_h c_h e^{2\pi i h(\phi + t)/N}` over the
    whole record (:math:`\phi` = ``phase``) and returns :math:`c_h` (amplitude
    :math:`|c_h|`, phase :math:`\arg c_h`; :math:`c_0` real).  For a record of whole
    periods this is the DFT; it extracts the steady periodic part (e.g. the 4/rev
    vibratory load), and removes the random (non-periodic) response -- it is a
    measurement, not a pre-filter for identification.

    Returns
    -------
    ndarray, complex, shape (len(harmonics), channels)
    """
    period = _positive_int("period", period)
    arr = np.asarray(y, dtype=float)
    col = arr[:, None] if arr.ndim == 1 else arr
    if col.ndim != 2 or not np.all(np.isfinite(col)):
        raise InvalidArgumentError("y", "must be a finite array of shape (samples,) or (samples, channels)")
    hs = list(_harmonics(harmonics, period))
    theta = 2 * np.pi * (phase + np.arange(col.shape[0])) / period
    basis, index = [], []
    for i, h in enumerate(hs):
        basis.append(np.cos(h * theta))
        index.append((i, 1.0))
        if 0 < 2 * h < period:
            basis.append(-np.sin(h * theta))
            index.append((i, 1j))
    coef, *_ = np.linalg.lstsq(np.stack(basis, axis=1), col, rcond=None)
    out = np.zeros((len(hs), col.shape[1]), dtype=complex)
    for (i, unit), row in zip(index, coef):
        out[i] += unit * row
    return out
