"""The thesis' Tables 5.2 to 5.4 (Chapter 5, Section 5.1): BC, DMP and GMM on PICK, PLACE and POUR,
typed in from the thesis as printed (the strings keep its digits), in Table 5.1's units: RMSE_pos, EE_pos
and d_H in m, RMSE_ori and EE_ori in deg, J in m/s^3 (as Table 5.1 prints it; J is defined by Eq. 4.11,
whose unit would be m^2/s^3), t_train in s.

The thesis gives no number of demonstrations per skill and does not say how they were split
(`skills.evaluation.in_sample` is the protocol read from it).
"""

from __future__ import annotations

from dataclasses import dataclass

METHODS = ("BC", "DMP", "GMM")
COLUMNS = ("RMSE_pos", "RMSE_ori", "EE_pos", "EE_ori", "d_H", "J", "t_train")
UNITS = {"RMSE_pos": "m", "RMSE_ori": "deg", "EE_pos": "m", "EE_ori": "deg", "d_H": "m", "J": "m/s^3",
         "t_train": "s"}   # Table 5.1
# our column (`skills.metrics.COLUMNS`) -> the thesis' set beside it, where the names differ
BESIDE = {"J_acc": "J"}   # the thesis defines J by Eq. 4.11, our J_acc


@dataclass(frozen=True)
class ThesisTable:
    """One of the tables: its number, the skill, and per method the printed values in `COLUMNS` order."""

    number: str
    skill: str
    printed: dict[str, tuple[str, ...]]

    def row(self, method: str) -> dict[str, str]:
        """The printed values of one method ("BC", "DMP", "GMM") by column."""
        return dict(zip(COLUMNS, self.printed[method], strict=True))


TABLES = {table.skill: table for table in (
    ThesisTable("5.2", "pick", {
        "BC": ("0.22", "10.29", "9.45E-03", "0.33", "0.15", "2348.81", "34.52"),
        "DMP": ("0.15", "6.55", "2.74E-07", "0.0002", "0.18", "335.11", "0.47"),
        "GMM": ("0.063", "5.0047", "1.76E-02", "1.63", "0.051", "89.011", "2.03")}),
    ThesisTable("5.3", "place", {
        "BC": ("0.14", "36.02", "7.95E-04", "0.41", "0.11", "755.22", "35.21"),
        "DMP": ("0.25", "47.13", "3.35E-07", "0.0002", "0.21", "469.69", "0.45"),
        "GMM": ("0.17", "39.18", "2.12E-01", "11.27", "0.20", "162.69", "2.10")}),
    ThesisTable("5.4", "pour", {
        "BC": ("0.09", "59.27", "5.45e-04", "0.35", "0.14", "892.38", "51.47"),
        "DMP": ("0.15", "61.13", "2.8e-07", "2.3E-04", "0.31", "809.05", "0.67"),
        "GMM": ("0.09", "17.38", "4.3e-02", "24.07", "0.22", "473.60", "3.06")}),
)}
