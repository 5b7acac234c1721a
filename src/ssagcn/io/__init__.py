"""Files and formats: the one track reader (tracks), SHA-256 checks, atomic writes, torch files."""
