"""The small core every part of SpecFuse may import: conventions, geometry, messages, parameter types,
role interfaces, the config mechanism and errors. It imports nothing else of SpecFuse."""
