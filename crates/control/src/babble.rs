//! Motor babbling; filled in by its issue.
