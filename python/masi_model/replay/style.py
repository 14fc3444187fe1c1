"""How a replay looks: resolution, trails and the colours of agents, relations and paths."""

#: Resolution of the gif / mp4 pictures (dots per inch; they are 11 inches wide).
DPI = 90
#: How far back the trails reach (seconds).
TRAIL_S = 2.0
# Relations (links and member numbers) by d_QTC between the predicted and the true state.
COLORS = {"good": "#1a9850", "close": "#e08214", "far": "#c51b7d", "none": "#9e9e9e"}
PATHS = {  # name: (colour, matplotlib style, dash pattern for the html player)
    "truth": ("#333333", "--", [6, 4]),
    "ts": ("#0b3d91", "-", []),
    "cv": ("#7b4fc9", ":", [2, 3]),
}
PERSON, ROBOT, OBJECT, EGO = "#1f77b4", "#d62728", "#8c564b", "#ff7f0e"
