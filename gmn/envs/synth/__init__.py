"""The built-in procedural benchmark (SPEC §4): AI2-THOR-like kitchens, living rooms, bedrooms and
bathrooms written in the offline scene format (SPEC §3). Entry point: :func:`generate.synth`
(``gmn data synth``); see docs/benchmark.md.
"""
