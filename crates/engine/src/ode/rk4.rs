use super::bs23::hermite;
use super::{OdeSystem, StepError, Stepper, Work};

/// Classical fixed-step Runge–Kutta 4 with cubic Hermite dense output: the analogue of the
/// paper's fixed-step Simulink solve (1 ms), kept as a baseline. No error control.
#[derive(Clone, Debug)]
pub struct Rk4Fixed {
    h: f64,
    t: f64,
    t_prev: f64,
    y: Vec<f64>,
    y_prev: Vec<f64>,
    f: Vec<f64>,
    f_prev: Vec<f64>,
    k: [Vec<f64>; 3],
    ytmp: Vec<f64>,
    work: Work,
}

impl Rk4Fixed {
    pub fn new(n: usize, h_s: f64) -> Self {
        let v = || vec![0.0; n];
        Rk4Fixed {
            h: h_s,
            t: 0.0,
            t_prev: 0.0,
            y: v(),
            y_prev: v(),
            f: v(),
            f_prev: v(),
            k: [v(), v(), v()],
            ytmp: v(),
            work: Work::default(),
        }
    }
}

impl Stepper for Rk4Fixed {
    fn name(&self) -> &'static str {
        "rk4-fixed"
    }

    fn reset<S: OdeSystem>(&mut self, sys: &mut S, t: f64, y: &[f64]) -> Result<(), S::Error> {
        self.t = t;
        self.t_prev = t;
        self.y.copy_from_slice(y);
        self.y_prev.copy_from_slice(y);
        sys.rhs(t, &self.y, &mut self.f)?;
        self.f_prev.copy_from_slice(&self.f);
        self.work.rhs_evals += 1;
        self.work.resets += 1;
        Ok(())
    }

    fn step<S: OdeSystem>(&mut self, sys: &mut S, t_max: f64) -> Result<f64, StepError<S::Error>> {
        let clamped = self.h >= t_max - self.t;
        let h = if clamped { t_max - self.t } else { self.h };
        let (t, n) = (self.t, self.y.len());
        for i in 0..n {
            self.ytmp[i] = self.y[i] + 0.5 * h * self.f[i];
        }
        sys.rhs(t + 0.5 * h, &self.ytmp, &mut self.k[0])
            .map_err(StepError::System)?;
        for i in 0..n {
            self.ytmp[i] = self.y[i] + 0.5 * h * self.k[0][i];
        }
        sys.rhs(t + 0.5 * h, &self.ytmp, &mut self.k[1])
            .map_err(StepError::System)?;
        for i in 0..n {
            self.ytmp[i] = self.y[i] + h * self.k[1][i];
        }
        sys.rhs(t + h, &self.ytmp, &mut self.k[2]).map_err(StepError::System)?;
        std::mem::swap(&mut self.y_prev, &mut self.y);
        std::mem::swap(&mut self.f_prev, &mut self.f);
        for i in 0..n {
            let k = &self.k;
            self.y[i] = self.y_prev[i] + h / 6.0 * (self.f_prev[i] + 2.0 * k[0][i] + 2.0 * k[1][i] + k[2][i]);
        }
        self.t_prev = t;
        self.t = if clamped { t_max } else { t + h };
        sys.rhs(self.t, &self.y, &mut self.f).map_err(StepError::System)?;
        self.work.rhs_evals += 4;
        self.work.steps += 1;
        Ok(self.t)
    }

    fn t(&self) -> f64 {
        self.t
    }

    fn y(&self) -> &[f64] {
        &self.y
    }

    fn interpolate(&self, t: f64, out: &mut [f64]) {
        hermite(
            self.t_prev,
            self.t,
            &self.y_prev,
            &self.f_prev,
            &self.y,
            &self.f,
            t,
            out,
        );
    }

    fn work(&self) -> Work {
        self.work
    }
}
