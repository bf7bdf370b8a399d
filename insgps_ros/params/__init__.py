"""Parameters: one module per node of DESIGN.md's graph and per offline tool, one spec style.

Where a parameter enters: ``config/<name>.yaml`` holds node ``<name>`` (ROS 2 params-file
format, units in the key names) and ``insgps_ros/params/<name>.py`` declares its keys and builds
the typed settings the code uses.

    nodes         timebase, imu_sampler, gps_parser, mechanization, ekf
    offline tools gnss (insgps gnss), gnss_sim (GPS observable simulator), imu_sim (insgps imu-sim),
                  receiver_sim (insgps receiver-sim); insgps imu-calibrate writes mechanization.yaml
    machinery     spec (ParamSpec, Params, load_node, declare_node, ConfigError), files (where the
                  shipped files are: the checkout's config/ or the wheel's insgps_ros/config/),
                  units (deg, %, mg, deg/h -> SI)

The rules (:mod:`.spec`): no default in code, the shipped files are the defaults; a missing
section or key is an error naming file, node and key ("missing"); an unknown key is refused; a
bad value names file, node, key, value and what is allowed; single values are overridden with
``node.key=value``. A node declares the same specs on rclpy with :func:`.spec.declare_node`
(type, description with unit, range, read-only; every value from its ``--params-file``).

Adding a node's parameters (e.g. the ekf's filter tuning, with nav/filter/ dataclasses):

1. In ``params/<node>.py`` append :class:`.spec.ParamSpec` entries to ``SPECS``: the name carries
   the unit (``gyro_noise_dps_per_rthz``, ``gate_sigma``), ``type`` is float/int/bool/str/list,
   ``unit`` and ``description`` say what it is (cite the thesis equation), ``minimum``/``maximum``
   /``choices``/``length`` what is allowed, ``read_only=False`` only for what may change while
   the node runs.
2. Add the keys with their values and a comment per key to ``config/<node>.yaml``
   (``tests/params/test_spec.py`` checks that file and specs match key for key).
3. Write ``build(p: Params) -> YourConfig`` that converts units (:mod:`.units`) and constructs the
   nav dataclass inside :func:`.spec.build_nav` (a NavError becomes a ConfigError naming the
   file), and a ``load_*(path=None, overrides=None)`` for the offline commands. Typed accessors:
   ``p.number``, ``p.integer``, ``p.flag``, ``p.text``, ``p.numbers``; ``p.error(key, why)`` for a
   combination the specs allow but the node cannot use.
4. The node: ``params = declare_node(self, SPECS); config = build(params)`` in its constructor.
"""
