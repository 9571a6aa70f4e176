//! The read-only status page, `/metrics` and `/api/results` (issue 14, point 5).
