//! Shared reference problems for hertzchain tests.
