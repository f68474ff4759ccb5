"""Parameter files of the motion engine (JSON, SI units); a package so they ship as data."""
