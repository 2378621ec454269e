"""The results table of record (schema, migration, reading), provenance (versions, code
hashes, machine) and the results-directory lock."""
