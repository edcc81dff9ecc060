//! purkinje-reservoir: see the crate description; modules are added by their issue.
