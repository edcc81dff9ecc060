//! Babbling datasets; filled in by its issue.
