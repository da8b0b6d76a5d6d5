mod calibration;
pub use calibration::{
    calibrate, laplace_log_evidence, parse_label, sensitivities, CalibrationError, CalibrationOptions, CalibrationResult, FrequencyData,
    MeasuredFrequency, ModeFit, ParameterResult, Predicted, PARAMETERS, PREDICTION_LIMIT_HZ,
};
mod gauss_newton;
pub use gauss_newton::{chi2_survival, fit, predictive_check, Fit, FitError, Forward, Parameter};
mod measurements;
pub use measurements::{FrequencyObservation, FrfObservation, MeasurementError, Measurements, StrainComponent, StrainObservation};
