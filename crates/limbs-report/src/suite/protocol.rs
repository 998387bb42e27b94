//! The paper's tables as data: each table's sections (a task, its training scenario, its
//! zero-shot rows) and the paper's own numbers.

/// One section of a table: a training task, its training scenario and its zero-shot rows.
#[derive(Debug, Clone, Copy)]
pub struct Section {
    /// Task folder of the models tree (`standup`, `standup-wind`, `locomotion`).
    pub task: &'static str,
    /// Section title, as in the paper.
    pub title: &'static str,
    /// Row label and scenario of the training environment.
    pub training: (&'static str, &'static str),
    /// Row labels and scenarios of the zero-shot environments.
    pub zero_shot: &'static [(&'static str, &'static str)],
}

impl Section {
    /// The section's scenarios: its training scenario, then its zero-shot ones.
    pub fn scenarios(&self) -> impl Iterator<Item = &'static str> {
        std::iter::once(self.training.1).chain(self.zero_shot.iter().map(|z| z.1))
    }
}

/// Table 1 of the paper: zero-shot generalisation to the number of limbs.
pub const TABLE1: &[Section] = &[
    Section {
        task: "standup",
        title: "Standing Up Task",
        training: ("Standing Up", "standup"),
        zero_shot: &[
            ("More (2x) Limbs", "standup-more"),
            ("Fewer (.5x) Limbs", "standup-fewer"),
        ],
    },
    Section {
        task: "standup-wind",
        title: "Standing Up in the Wind Task",
        training: ("Stand-Up in Wind", "standup-wind"),
        zero_shot: &[("2x Limbs + (S)Wind", "standup-wind-more")],
    },
    Section {
        task: "locomotion",
        title: "Locomotion Task",
        training: ("Locomotion", "locomotion"),
        zero_shot: &[
            ("More (2x) Limbs", "locomotion-more"),
            ("Fewer (.5x) Limbs", "locomotion-fewer"),
        ],
    },
];

/// Table 2 of the paper: zero-shot generalisation to novel environments.
pub const TABLE2: &[Section] = &[
    Section {
        task: "standup",
        title: "Standing Up Task",
        training: ("Standing Up", "standup"),
        zero_shot: &[
            ("Water + 2x Limbs", "standup-water-more"),
            ("Winds", "standup-winds"),
            ("Strong Winds", "standup-strong-winds"),
        ],
    },
    Section {
        task: "standup-wind",
        title: "Standing Up in the Wind Task",
        training: ("Stand-Up in Wind", "standup-wind"),
        zero_shot: &[
            ("(S)trong Wind", "standup-wind-strong"),
            ("Water+2x+SWd", "standup-wind-water-more-strong"),
        ],
    },
    Section {
        task: "locomotion",
        title: "Locomotion Task",
        training: ("Locomotion", "locomotion"),
        zero_shot: &[
            ("Water + 2x Limbs", "locomotion-water-more"),
            ("Hurdles", "locomotion-hurdles"),
            ("Gaps in Terrain", "locomotion-gaps"),
            ("Bi-modal Bumps", "locomotion-bimodal"),
            ("Stairs", "locomotion-stairs"),
            ("Inside Valley", "locomotion-valley"),
        ],
    },
];

/// The paper's numbers for one row of its Tables 1 and 2: raw scores in the paper's own
/// units (stand-up: the summed top height over 1200 steps of its Unity limbs; locomotion:
/// distance), for DGN with messages and the monolithic policy on a dynamic and on a fixed
/// body (`None`: the paper's n/a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// The scenario of our row.
    pub scenario: &'static str,
    /// DGN (ours, in the paper).
    pub dgn: f64,
    /// Monolithic policy, dynamic graph.
    pub monolithic_dynamic: Option<f64>,
    /// Monolithic policy, static graph.
    pub monolithic_fixed: Option<f64>,
}

pub(crate) const fn row(
    scenario: &'static str,
    dgn: f64,
    monolithic_dynamic: Option<f64>,
    monolithic_fixed: Option<f64>,
) -> PaperRow {
    PaperRow {
        scenario,
        dgn,
        monolithic_dynamic,
        monolithic_fixed,
    }
}

/// Every row of the paper's Tables 1 and 2 (Pathak et al. 2019), transcribed.
pub const PAPER: &[PaperRow] = &[
    row("standup", 17518.0, Some(4104.0), Some(5351.0)),
    row("standup-more", 19796.0, None, None),
    row("standup-fewer", 10839.0, None, None),
    row("standup-water-more", 16871.0, None, None),
    row("standup-winds", 16803.0, Some(3923.0), Some(4531.0)),
    row("standup-strong-winds", 15853.0, Some(3937.0), Some(4961.0)),
    row("standup-wind", 18423.0, Some(4176.0), Some(4500.0)),
    row("standup-wind-more", 15351.0, None, None),
    row("standup-wind-strong", 17384.0, Some(4010.0), Some(4507.0)),
    row("standup-wind-water-more-strong", 17068.0, None, None),
    row("locomotion", 8.71, Some(0.96), Some(2.96)),
    row("locomotion-more", 5.47, None, None),
    row("locomotion-fewer", 6.64, None, None),
    row("locomotion-water-more", 6.57, None, None),
    row("locomotion-hurdles", 6.39, Some(-0.77), Some(-3.12)),
    row("locomotion-gaps", 3.25, Some(-0.32), Some(2.09)),
    row("locomotion-bimodal", 6.62, Some(-0.56), Some(-0.44)),
    row("locomotion-stairs", 6.6, Some(-8.8), Some(-3.65)),
    row("locomotion-valley", 5.29, Some(0.47), Some(-1.35)),
];

/// The paper's row for `scenario`, if the paper has one.
pub fn paper_row(scenario: &str) -> Option<&'static PaperRow> {
    PAPER.iter().find(|r| r.scenario == scenario)
}
