//! Generated models.
#![no_std]
