//! purkinje-report: see the crate description; modules are added by their issue.
