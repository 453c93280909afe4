"""The built-in procedural benchmark (docs/benchmark.md): AI2-THOR-like kitchens, living rooms, bedrooms and
bathrooms written in the offline scene format (docs/data_format.md). Entry point: :func:`generate.synth`
(``gmn data synth``); see docs/benchmark.md.
"""
