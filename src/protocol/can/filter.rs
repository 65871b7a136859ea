//! Kernel receive filters (`setsockopt(SOL_CAN_RAW, CAN_RAW_FILTER, …)`).
//!
//! The kernel passes a frame when `(frame.can_id & mask) == (id & mask)` for
//! any filter. Every filter here is exact: the mask covers the 11 identifier
//! bits *and* the EFF and RTR flags, so an extended frame or a remote request
//! that happens to share the numeric identifier is dropped in the kernel.
//! Error frames are not affected by these filters; they are enabled with
//! `CAN_RAW_ERR_FILTER` ([`super::errframe::RECOMMENDED_ERR_MASK`]).

use super::frame::{CAN_EFF_FLAG, CAN_RTR_FLAG, CAN_SFF_MASK, Frame};

/// One `struct can_filter`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Filter {
    /// `can_id`.
    pub id: u32,
    /// `can_mask`.
    pub mask: u32,
}

impl Filter {
    /// The mask of an exact standard-data-frame filter.
    pub const EXACT_STD_MASK: u32 = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;

    /// Passes exactly standard data frames with identifier `id`.
    pub(crate) const fn exact(id: u16) -> Filter {
        Filter {
            id: (id as u32) & CAN_SFF_MASK,
            mask: Self::EXACT_STD_MASK,
        }
    }

    /// What the kernel does with `f` under this filter.
    pub(crate) const fn matches(&self, f: &Frame) -> bool {
        (f.id & self.mask) == (self.id & self.mask)
    }
}

/// Capacity of a [`FilterList`].
pub const FILTER_CAPACITY: usize = 16;

/// A fixed-capacity filter list.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FilterList {
    filters: [Filter; FILTER_CAPACITY],
    len: usize,
}

impl FilterList {
    pub(crate) fn push_exact(&mut self, id: u16) {
        debug_assert!(self.len < FILTER_CAPACITY, "FilterList overflow");
        if let Some(slot) = self.filters.get_mut(self.len) {
            *slot = Filter::exact(id);
            self.len += 1;
        }
    }

    /// The filters.
    pub fn as_slice(&self) -> &[Filter] {
        &self.filters[..self.len]
    }

    /// Whether the kernel would pass `f` (error frames aside).
    pub fn passes(&self, f: &Frame) -> bool {
        self.as_slice().iter().any(|x| x.matches(f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_filter_rejects_extended_and_remote_twins() {
        let fl = Filter::exact(0x111);
        let mut f = Frame::standard(0x111, &[0; 8]).unwrap();
        assert!(fl.matches(&f));
        f.id |= CAN_RTR_FLAG;
        assert!(!fl.matches(&f));
        f.id = CAN_EFF_FLAG | 0x111;
        assert!(!fl.matches(&f));
        f.id = 0x112;
        assert!(!fl.matches(&f));
    }
}
