//! The worker processes another crosswalk starts from its own binary: a SUMO worker (the
//! libsumo backend in a process of its own) and an episode worker (a batch's episode).

use std::ffi::OsStr;

/// Serve as the worker `first_arg` names, and return its exit code; None when the
/// argument names no worker (a command).
pub fn serve(first_arg: &OsStr) -> Option<i32> {
    if first_arg == crosswalk_sim::worker::WORKER_ARG {
        return Some(crosswalk_sim::worker::serve());
    }
    if first_arg == crosswalk_batch::batch::worker::EPISODE_WORKER_ARG {
        return Some(crosswalk_batch::batch::worker::serve());
    }
    None
}
