"""The calibration step of the learning phase (``detector.calibration`` says what is measured
and why): ``thresholds`` renders the calibration scenes and learns each object's score
threshold per method; ``room_banks`` collects each object's windows on the room and replays
the room check.
"""
