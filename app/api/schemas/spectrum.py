"""The body of GET /api/spectrum."""

from __future__ import annotations

from pydantic import Field

from app.api.schemas.base import Out


class SpectrumChannelOut(Out):
    """One channel's spectrum over the window."""

    amplitude_n: list[float] = Field(description="amplitude per point of freq_hz, to 6 significant digits: a "
                                     "sinusoid of amplitude A on a bin shows as A; the first point holds "
                                     "|mean_n| (N)")  # fmt: skip
    mean_n: float = Field(description="the channel's mean over the window (N)")
    harmonics_n: list[float] = Field(description="the amplitude at each of harmonics_hz, from every bin; "
                                     "the first, once per revolution, is runout's (N)")  # fmt: skip


class AliasOut(Out):
    """Where a tooth harmonic above the Nyquist frequency shows after sampling."""

    freq_hz: float = Field(description="the folded frequency (Hz), in [0, nyquist_hz]")
    order: int = Field(description="which multiple of the tooth-passing frequency folds there (1)")


class SpectrumOut(Out):
    """Amplitude spectra of the newest samples: the dynamometer's feed and feed-normal force and the
    controlled revolution mean, over whole revolutions at one spindle speed (docs/api.md, Spectrum).
    With ready false the window has no samples to transform yet and reason says why; the fields of the
    window and the marks are then absent."""

    ready: bool = Field(description="a spectrum was taken; false: see reason")
    reason: str = Field(description="why there is no spectrum (empty when ready)")
    fields: list[str] = Field(description="the channels transformed, as asked")
    window: str = Field(description="the window applied before the DFT: hann (periodic)")
    ts_s: float = Field(description="sample time (s)")
    teeth: int = Field(description="the cutter's teeth, for the tooth-passing marks (1)")
    seconds_asked: float = Field(description="the longest window asked for (s)")
    samples: int = Field(description="samples transformed (samples)")
    revolutions: int = Field(description="whole spindle revolutions the samples span (rev)")
    t_from_s: float | None = Field(default=None, description="machine time of the window's first sample (s)")
    t_to_s: float | None = Field(default=None, description="machine time of the window's last sample (s)")
    spindle_rpm: float | None = Field(default=None, description="the spindle speed over the window (1/min)")
    spindle_hz: float | None = Field(default=None, description="spindle frequency f_sp = rpm/60 (Hz)")
    tooth_hz: float | None = Field(default=None, description="tooth-passing frequency teeth·f_sp (Hz)")
    nyquist_hz: float | None = Field(default=None, description="half the sampling frequency (Hz)")
    resolution_hz: float | None = Field(default=None, description="bin spacing 1/(samples·ts_s) (Hz)")
    bins: int | None = Field(default=None, description="bins of the spectrum, 0 … nyquist_hz (1)")
    points: int | None = Field(default=None, description="points sent, ≤ max_points: bins in groups, each "
                               "group's largest amplitude at its middle frequency (1)")  # fmt: skip
    noise_floor_n: float | None = Field(default=None, description="the rms amplitude white noise of the "
                                        "scenario's dynamometer σ shows per bin in ff_n and ffn_n, "
                                        "σ·√(6/samples) (N)")  # fmt: skip
    harmonics_hz: list[float] | None = Field(default=None, description="k·spindle_hz for k = 1, 2, … up to "
                                             "nyquist_hz; every teeth-th is a tooth-passing harmonic "
                                             "(Hz)")  # fmt: skip
    aliases: list[AliasOut] | None = Field(default=None, description="where the tooth harmonics up to "
                                           "the sampling frequency fold to, those not on a "
                                           "harmonic")  # fmt: skip
    freq_hz: list[float] = Field(description="frequencies of the points, ascending, to 6 significant digits "
                                 "(Hz)")  # fmt: skip
    channels: dict[str, SpectrumChannelOut] = Field(description="per channel of fields, its spectrum")
