"""The map formats: one module a format, and what their readers share (:mod:`._read`)."""
