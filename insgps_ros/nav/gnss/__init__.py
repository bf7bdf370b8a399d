"""GNSS core: observation and ephemeris types, broadcast orbits, observation models, differencing.

Thesis chapter 4 and section 5.3.2. Pure numpy; readers and decoders live in :mod:`insgps_ros.io`
and produce the types of :mod:`insgps_ros.nav.gnss.types`.
"""
