//! Tracking metrics of a recorded run (SPEC section 6).
