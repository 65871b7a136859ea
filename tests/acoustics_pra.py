"""The simulator's reverberant rendering against pyroomacoustics.

Reads a job (JSON, argv[1]) written by tests/it/acoustics_pra_peer.rs: the
room, the speaker, microphone pairs and, per pair, our rendering (raw
little-endian float32, interleaved left/right) of continuous noise and of
interrupted noise. Builds the same shoebox room in pyroomacoustics
(Sabine's absorption for the RT60, its own image order for it) and
measures both renderings with the SAME functions:

- level: mean power, dB re the direct sound at 1 m;
- RT60: interrupted noise (ISO 3382), the decay of the 10 ms energy
  envelope averaged over the bursts, fitted from -5 to -25 dB (T20 x 3);
- ITD: GCC-PHAT peak with parabolic interpolation, as a lateral angle.

Prints one JSON object: per pair, ours and pyroomacoustics'.
"""

import json
import sys

import numpy as np
import pyroomacoustics as pra
from scipy.signal import fftconvolve


def gcc_phat_angle(l, r, fs, d, c):
    """GCC-PHAT over 200 Hz - 8 kHz (inside every rendering's band)."""
    n = 1 << int(np.ceil(np.log2(len(l) + len(r))))
    L, R = np.fft.rfft(l, n), np.fft.rfft(r, n)
    x = L * np.conj(R)
    x /= np.maximum(np.abs(x), 1e-20)
    f = np.arange(len(x)) * fs / n
    x[(f < 200) | (f > 8000)] = 0
    cc = np.fft.irfft(x, n)
    m = int(np.ceil(d / c * fs)) + 2
    cc = np.concatenate((cc[-m:], cc[: m + 1]))
    k = int(np.argmax(cc))
    if 0 < k < len(cc) - 1:
        a, b, g = cc[k - 1], cc[k], cc[k + 1]
        k = k + 0.5 * (a - g) / (a - 2 * b + g)
    # cc peaks at lag k where l(t + k) matches r(t): the LEFT channel leads
    # by -k samples; a lead on the left is a positive lateral angle.
    lead_s = -(k - m) / fs
    return float(np.degrees(np.arcsin(np.clip(lead_s * c / d, -1, 1))))


def decay_rt60(x, fs, on_s, off_s, skip_s):
    """T20 x 3 of the averaged decays after each burst's end."""
    period = int(round((on_s + off_s) * fs))
    on = int(round(on_s * fs))
    win = int(round(0.01 * fs))
    e = x.astype(np.float64) ** 2
    env = np.convolve(e, np.ones(win) / win, mode="same")
    first = int(np.ceil(skip_s * fs / period))
    decays = []
    k = first
    while (k + 1) * period <= len(x):
        start = k * period + on
        decays.append(env[start : start + int(off_s * fs)])
        k += 1
    d = np.mean(decays, axis=0)
    steady = np.mean(env[first * period + on // 2 : first * period + on - win])
    db = 10 * np.log10(np.maximum(d / steady, 1e-30))
    t = np.arange(len(db)) / fs
    # From the first crossing of -5 dB to the first of -25 dB.
    i0 = int(np.argmax(db <= -5))
    i1 = int(np.argmax(db <= -25))
    sel = np.zeros_like(db, dtype=bool)
    sel[i0:i1] = True
    slope = np.polyfit(t[sel], db[sel], 1)[0]
    return float(-60.0 / slope)


def main():
    job = json.load(open(sys.argv[1]))
    fs, c, d = job["fs"], job["c"], job["mic_spacing_m"]
    dims = job["room_m"]
    pra.constants.set("c", c)
    e_abs, max_order = pra.inverse_sabine(job["rt60_s"], dims, c=c)
    room = pra.ShoeBox(
        dims, fs=fs, materials=pra.Material(e_abs), max_order=max_order, air_absorption=False
    )
    z = job["height_m"]
    room.add_source(job["speaker_m"] + [z])
    mics = []
    for p in job["pairs"]:
        mics += [p["left_m"] + [z], p["right_m"] + [z]]
    room.add_microphone_array(np.array(mics).T)
    room.compute_rir()
    # The same geometry anechoic: pyroomacoustics' direct-path scale.
    free = pra.ShoeBox(dims, fs=fs, materials=pra.Material(e_abs), max_order=0, air_absorption=False)
    free.add_source(job["speaker_m"] + [z])
    free.add_microphone_array(np.array(mics).T)
    free.compute_rir()
    rng = np.random.default_rng(7)
    n = int(job["continuous_s"] * fs)
    white = rng.standard_normal(n)
    on_s, off_s = job["burst_on_s"], job["burst_off_s"]
    nb = int(job["bursty_s"] * fs)
    gate = (np.arange(nb) % int(round((on_s + off_s) * fs))) < int(round(on_s * fs))
    bursty = rng.standard_normal(nb) * gate
    skip = job["skip_s"]
    out = {"pra": pra.__version__, "e_absorption": float(e_abs), "max_order": int(max_order), "pairs": []}
    for i, p in enumerate(job["pairs"]):
        res = {"distance_m": p["distance_m"], "true_deg": p["true_deg"]}
        # pyroomacoustics: its RIRs (direct path 1/(4 pi r)).
        hl, hr = room.rir[2 * i][0], room.rir[2 * i + 1][0]
        # Scale so that the direct sound has gain 1/r (as ours).
        fl, fr = free.rir[2 * i][0], free.rir[2 * i + 1][0]
        r = np.array(p["left_m"] + [z]) - np.array(job["speaker_m"] + [z])
        direct = np.sqrt(np.sum(fl**2)) * np.linalg.norm(r)
        scale = 1.0 / direct
        yl = fftconvolve(white, hl * scale)[:n]
        yr = fftconvolve(white, hr * scale)[:n]
        s0 = int(skip * fs)
        res["pra_level_db"] = float(10 * np.log10(np.mean(np.concatenate([yl[s0:], yr[s0:]]) ** 2)))
        res["pra_deg"] = gcc_phat_angle(yl[s0:], yr[s0:], fs, d, c)
        bl = fftconvolve(bursty, hl * scale)[:nb]
        res["pra_rt60_s"] = decay_rt60(bl, fs, on_s, off_s, skip)
        # Ours.
        ours = np.fromfile(p["continuous"], dtype="<f4").reshape(-1, 2) / job["amp_1m"]
        ol, orr = ours[s0:, 0].astype(np.float64), ours[s0:, 1].astype(np.float64)
        res["ours_level_db"] = float(10 * np.log10(np.mean(np.concatenate([ol, orr]) ** 2)))
        res["ours_deg"] = gcc_phat_angle(ol, orr, fs, d, c)
        ob = np.fromfile(p["bursty"], dtype="<f4").reshape(-1, 2)[:, 0].astype(np.float64)
        res["ours_rt60_s"] = decay_rt60(ob, fs, on_s, off_s, skip)
        out["pairs"].append(res)
    json.dump(out, sys.stdout)


main()
