mod calibration;
pub use calibration::{
    calibrate, parse_label, sensitivities, CalibrationError, CalibrationOptions, CalibrationResult, ModeFit, ParameterResult, Predicted,
    PAIRING_RATIO, PARAMETERS, PREDICTION_LIMIT_HZ,
};
mod gauss_newton;
pub use gauss_newton::{
    chi2_survival, fit, laplace_log_evidence, predictive_check, Bounds, Convergence, Fit, FitError, FitOptions, Forward, ModelFailure,
    Parameter, Scaling, Termination,
};
mod measurements;
pub use measurements::{
    FrequenciesKey, FrequencyObservation, FrfObservation, MeasurementError, Measurements, StrainComponent, StrainObservation, BUNDLED,
};
