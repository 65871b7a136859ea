//! Exit codes (sysexits.h), chosen from the error chain.

/// Process exit codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub(crate) enum Exit {
    /// A generic runtime failure.
    Failure = 1,
    /// Bad input data (EX_DATAERR): malformed WAV, bad scenario, …
    DataErr = 65,
    /// An input file does not exist or cannot be read (EX_NOINPUT).
    NoInput = 66,
    /// A required service or device is unavailable (EX_UNAVAILABLE).
    Unavailable = 69,
    /// An internal error: a thread panicked (EX_SOFTWARE).
    Software = 70,
    /// An invalid configuration (EX_CONFIG).
    Config = 78,
}

/// The exit code for an error: the first cause in the chain that is known.
pub(crate) fn classify(err: &anyhow::Error) -> Exit {
    for cause in err.chain() {
        if let Some(e) = cause.downcast_ref::<crate::daemon::run::DaemonError>() {
            use crate::daemon::run::DaemonError as D;
            match e {
                D::Panicked(_) => return Exit::Software,
                D::Socket(crate::daemon::threads::socket::SocketError::InUse(_)) => {
                    return Exit::Unavailable;
                }
                D::Pilot(_) | D::Localizer(_) | D::Protocol(_) => return Exit::Config,
                D::Socket(_) | D::Start(_) | D::Record(_) => return Exit::Unavailable,
            }
        }
        if let Some(e) = cause.downcast_ref::<crate::sim::ScenarioError>() {
            return match e {
                crate::sim::ScenarioError::Load(crate::config::ConfigError::Io { .. }) => {
                    Exit::NoInput
                }
                _ => Exit::DataErr,
            };
        }
        if let Some(e) = cause.downcast_ref::<crate::config::ConfigError>() {
            return match e {
                crate::config::ConfigError::Io { .. } => Exit::NoInput,
                _ => Exit::Config,
            };
        }
        if cause
            .downcast_ref::<crate::protocol::can::ProtocolError>()
            .is_some()
            || cause
                .downcast_ref::<crate::controller::ControllerError>()
                .is_some()
        {
            return Exit::Config;
        }
        if let Some(e) = cause.downcast_ref::<crate::analysis::AnalysisError>() {
            return match e {
                crate::analysis::AnalysisError::Config(_) => Exit::Config,
                _ => Exit::DataErr,
            };
        }
        if cause.downcast_ref::<crate::plot::PlotError>().is_some() {
            return Exit::Failure;
        }
        if let Some(e) = cause.downcast_ref::<crate::wav::WavError>() {
            return match e {
                crate::wav::WavError::Io { .. } => Exit::NoInput,
                _ => Exit::DataErr,
            };
        }
        if let Some(e) = cause.downcast_ref::<crate::localize::LocalizeError>() {
            return match e {
                crate::localize::LocalizeError::Config(_) => Exit::Config,
                // The configuration does not fit the file's sample rate.
                crate::localize::LocalizeError::SampleRate { .. } => Exit::DataErr,
            };
        }
        if let Some(e) = cause.downcast_ref::<std::io::Error>() {
            if e.kind() == std::io::ErrorKind::NotFound {
                return Exit::NoInput;
            }
        }
    }
    Exit::Failure
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_errors_are_data_errors_or_missing_input() {
        let bad = crate::sim::Scenario::from_toml("timeout_s = -1.0\n", "t.toml").unwrap_err();
        assert_eq!(classify(&anyhow::Error::new(bad)), Exit::DataErr);
        let missing = crate::sim::Scenario::from_file(std::path::Path::new("/nonexistent/x.toml"))
            .unwrap_err();
        assert_eq!(classify(&anyhow::Error::new(missing)), Exit::NoInput);
        let unknown = crate::sim::Scenario::builtin("nope").unwrap_err();
        assert_eq!(classify(&anyhow::Error::new(unknown)), Exit::DataErr);
    }
}
