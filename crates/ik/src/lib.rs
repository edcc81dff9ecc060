//! purkinje-ik: see the crate description; modules are added by their issue.
