//! The training progress bar.

use trainer::progress::Progress;

/// A progress bar on stderr (hidden when stderr is not a terminal). A run without one (a
/// log file, CI) keeps the messages as `trainer::progress` events at info level
/// (`RUST_LOG=trainer::progress=info`): a round's or checkpoint's figures are not lost.
pub struct Bar(indicatif::ProgressBar);

impl Bar {
    pub fn new(total: u64, unit: &str) -> Self {
        let bar = indicatif::ProgressBar::new(total);
        let template =
            format!("{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {unit} ETA {{eta}}  {{msg}}");
        if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
            bar.set_style(style.progress_chars("=> "));
        }
        Self(bar)
    }

    pub fn finish(&self) {
        self.0.finish();
    }
}

impl Progress for Bar {
    fn update(&self, done: u64, message: &str) {
        if self.0.is_hidden() {
            tracing::info!(target: "trainer::progress", done, "{message}");
        }
        self.0.set_position(done);
        self.0.set_message(message.to_owned());
    }
}
