import os
import sys

# Make the independent reference model importable as `reference`.
sys.path.insert(0, os.path.dirname(__file__))
