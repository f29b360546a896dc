//! Why a participant stopped, as data: who, what kind of stop, and at
//! which tick (the tick the participant itself was at). A participant that
//! fails writes its record into the run's folder (`failure_<role>.json`),
//! and the orchestrator reads it to tell the cause of a failed run from
//! the participants that only followed it, and to name the tick, without
//! reading the message's words.

use serde::{Deserialize, Serialize};

/// What kind of stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// Another participant stopped the run first (its STOP frame or the
    /// run's stop file): this one followed.
    FollowedStop,
    /// A peer this one waited for died.
    PeerDied,
    /// A peer on another host was lost over zenoh (it died, or its host
    /// or the network went away).
    PeerLost,
    /// Nobody connected to one of this participant's services within the
    /// join window (a participant never started or never joined).
    NeverJoined,
    /// The orchestrator that started this participant died.
    OrchestratorGone,
    /// Ctrl-C or SIGTERM asked it to stop.
    Interrupted,
    /// A peer was alive but sent nothing within the timeout.
    Silent,
    /// Anything else: a bad frame, a refused input, a controller's error,
    /// an I/O error (the message says which).
    Other,
}

/// One participant's stop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    pub kind: FailureKind,
    /// The tick this participant was at (None: before it knew of one).
    pub tick: Option<u64>,
    /// The message, in the user's terms, naming the participant.
    pub message: String,
    /// The peer this stop is about, by its sender id (the one whose STOP
    /// frame this participant followed, or the one that died or was lost).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peer: Option<u32>,
    /// The tick that peer named in its STOP frame (the tick it was at).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peer_tick: Option<u64>,
}

impl Failure {
    pub fn new(kind: FailureKind, tick: Option<u64>, message: impl Into<String>) -> Failure {
        Failure { kind, tick, message: message.into(), peer: None, peer_tick: None }
    }

    /// The same, about peer `id` (a sender id).
    pub fn with_peer(mut self, id: u32) -> Failure {
        self.peer = Some(id);
        self
    }

    /// Whether this stop only followed another's (not a cause).
    pub fn followed(&self) -> bool {
        matches!(
            self.kind,
            FailureKind::FollowedStop
                | FailureKind::PeerDied
                | FailureKind::PeerLost
                | FailureKind::OrchestratorGone
                | FailureKind::Interrupted
        )
    }

    /// Where a participant's record goes in the run's folder.
    pub fn file_name(role_tag: &str) -> String {
        format!("failure_{role_tag}.json")
    }

    /// Leave this record in the run's folder `dir` for the orchestrator
    /// (best effort: a folder already gone means nobody will read it).
    pub fn write_to(&self, dir: &std::path::Path, role_tag: &str) {
        if let Ok(text) = serde_json::to_string(self) {
            let _ = std::fs::write(dir.join(Self::file_name(role_tag)), text + "\n");
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// Any other error (a message) is a failure of kind `Other`.
impl From<String> for Failure {
    fn from(message: String) -> Failure {
        Failure { kind: FailureKind::Other, tick: None, message, peer: None, peer_tick: None }
    }
}

impl From<&str> for Failure {
    fn from(message: &str) -> Failure {
        Failure::from(message.to_string())
    }
}

impl From<Failure> for String {
    fn from(f: Failure) -> String {
        f.message
    }
}
