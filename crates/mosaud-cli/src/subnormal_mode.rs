//! The flush-to-zero mode of the network commands (`mosaud_nn::subnormals`).

/// Sets flush-to-zero for this thread and the torch worker threads started afterwards (call
/// it before any torch work); `setting` names where the choice came from, for the warning on
/// CPUs without such a mode.
pub fn set(flush: bool, setting: &str) {
    if mosaud_nn::subnormals::set_flush_to_zero(flush).is_none() && flush {
        tracing::warn!("{setting}: this CPU architecture has no flush-to-zero mode here; subnormals are kept");
    }
}
