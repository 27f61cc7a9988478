//! Launch files: placeholder, being written.
