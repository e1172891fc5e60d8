//! [`Notice`]: what a panel's last command did, the one line each panel shows under its buttons.

use std::fmt;

/// What a command did: what it did, or why it did not. Every panel's status line is one of
/// these, kept by the plugin that carried the command out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Notice {
    /// It went: what it did.
    Done(String),
    /// It did not: why.
    Failed(String),
}

impl Notice {
    /// It went: `what` it did.
    pub fn done(what: impl Into<String>) -> Self {
        Self::Done(what.into())
    }

    /// It did not, because of `why` (shown through its `Display`).
    pub fn failed(why: impl fmt::Display) -> Self {
        Self::Failed(why.to_string())
    }

    /// Done with the text of `Ok`, or failed with the error's `Display`.
    pub fn of<E: fmt::Display>(result: Result<String, E>) -> Self {
        match result {
            Ok(what) => Self::Done(what),
            Err(why) => Self::failed(why),
        }
    }

    /// Whether the command went.
    pub fn is_done(&self) -> bool {
        matches!(self, Self::Done(_))
    }

    /// The line shown.
    pub fn text(&self) -> &str {
        match self {
            Self::Done(t) | Self::Failed(t) => t,
        }
    }
}

impl fmt::Display for Notice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.text())
    }
}
