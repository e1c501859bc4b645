//! The runtime's errors: what failed (an iceoryx2 call, a socket, the scenario), with the
//! underlying error as its source. Binaries add their own context with `anyhow`.

/// An error of the runtime.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An operation failed: `what` says which (creating a publisher of `plant/truth`, ...).
    #[error("{what}")]
    Failed {
        /// The operation.
        what: String,
        /// Why.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The scenario cannot be used.
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// A value the runtime refuses (a run id, a port's type).
    #[error("{0}")]
    Invalid(String),
}

/// The runtime's results.
pub type Result<T> = std::result::Result<T, Error>;

/// Names the operation of a failed result, as `anyhow::Context` does.
pub trait Context<T> {
    /// `what` failed.
    fn context(self, what: &str) -> Result<T>;
    /// The operation `what()` names failed.
    fn with_context(self, what: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> Context<T> for std::result::Result<T, E> {
    fn context(self, what: &str) -> Result<T> {
        self.with_context(|| what.to_string())
    }

    fn with_context(self, what: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| Error::Failed {
            what: what(),
            source: Box::new(e),
        })
    }
}
