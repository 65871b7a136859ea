//! Linear convolution by FFT, for applying room impulse responses.
//!
//! Algorithm: zero-pad both signals to the next power of two at least
//! `len(x) + len(h) − 1`, multiply their real FFTs (realfft), transform back.
//! Done in f64 so that a 0.6 s response on a minute of audio keeps about
//! 1e-12 relative error.
//!
//! Invariants: the output has `len(x) + len(h) − 1` samples (empty when
//! either input is empty) and equals the direct-form sum up to rounding.

use realfft::RealFftPlanner;

/// The full linear convolution `x * h`.
pub(crate) fn convolve(x: &[f32], h: &[f32]) -> Vec<f32> {
    if x.is_empty() || h.is_empty() {
        return Vec::new();
    }
    let out_len = x.len() + h.len() - 1;
    // Short responses: the direct form is exact and fast enough.
    if h.len() <= 32 || x.len() <= 32 {
        let mut y = vec![0.0f64; out_len];
        for (i, &xv) in x.iter().enumerate() {
            for (j, &hv) in h.iter().enumerate() {
                y[i + j] += f64::from(xv) * f64::from(hv);
            }
        }
        return y.into_iter().map(|v| v as f32).collect();
    }
    let n = out_len.next_power_of_two();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut a: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
    a.resize(n, 0.0);
    let mut b: Vec<f64> = h.iter().map(|&v| f64::from(v)).collect();
    b.resize(n, 0.0);
    let mut fa = fwd.make_output_vec();
    let mut fb = fwd.make_output_vec();
    // The lengths come from the plans, so these cannot fail.
    let _ = fwd.process(&mut a, &mut fa);
    let _ = fwd.process(&mut b, &mut fb);
    for (p, q) in fa.iter_mut().zip(&fb) {
        *p *= *q;
    }
    // The imaginary parts at DC and Nyquist are zero up to rounding; the
    // transform uses only their real parts.
    fa[0].im = 0.0;
    if let Some(last) = fa.last_mut() {
        last.im = 0.0;
    }
    let mut y = inv.make_output_vec();
    let _ = inv.process(&mut fa, &mut y);
    let scale = 1.0 / n as f64;
    y.truncate(out_len);
    y.into_iter().map(|v| (v * scale) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn direct(x: &[f32], h: &[f32]) -> Vec<f64> {
        let mut y = vec![0.0; x.len() + h.len() - 1];
        for (i, &a) in x.iter().enumerate() {
            for (j, &b) in h.iter().enumerate() {
                y[i + j] += f64::from(a) * f64::from(b);
            }
        }
        y
    }

    #[test]
    fn fft_convolution_matches_the_direct_sum() {
        for (nx, nh) in [(1, 1), (5, 40), (100, 33), (1000, 257), (40, 1000)] {
            let x: Vec<f32> = (0..nx).map(|i| ((i * 7919) % 13) as f32 - 6.0).collect();
            let h: Vec<f32> = (0..nh)
                .map(|i| ((i * 104_729) % 17) as f32 * 0.1 - 0.8)
                .collect();
            let y = convolve(&x, &h);
            let d = direct(&x, &h);
            assert_eq!(y.len(), d.len());
            for (a, b) in y.iter().zip(&d) {
                assert!(
                    (f64::from(*a) - b).abs() < 1e-3 * (1.0 + b.abs()),
                    "{nx}x{nh}"
                );
            }
        }
        assert!(convolve(&[], &[1.0]).is_empty());
    }
}
