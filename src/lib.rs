pub mod dem;
