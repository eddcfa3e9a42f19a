pub mod dem;
pub mod service;
