//! An editable text of the curation screen (the reasoning, the tags): its lines and a
//! cursor. The state machine owns it and applies `Edit`s; the terminal side turns keys into
//! edits and draws it, so no UI crate reaches below `tui/`.

/// One editing step. Columns count characters, not bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edit {
    Char(char),
    Newline,
    Backspace,
    Delete,
    Left,
    Right,
    Up,
    Down,
    Home,
    End,
}

/// Lines of text and a cursor (row, column); never empty (one empty line at least).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextField {
    lines: Vec<String>,
    row: usize,
    col: usize,
    /// Shown greyed while the text is empty.
    pub placeholder: &'static str,
}

impl Default for TextField {
    fn default() -> Self {
        TextField { lines: vec![String::new()], row: 0, col: 0, placeholder: "" }
    }
}

fn byte_at(s: &str, col: usize) -> usize {
    s.char_indices().nth(col).map_or(s.len(), |(i, _)| i)
}

fn width(s: &str) -> usize {
    s.chars().count()
}

impl TextField {
    /// The text, the cursor at its start.
    pub fn new(text: &str, placeholder: &'static str) -> TextField {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        if lines.is_empty() {
            lines.push(String::new());
        }
        TextField { lines, row: 0, col: 0, placeholder }
    }

    pub fn lines(&self) -> &[String] {
        &self.lines
    }

    /// The whole text, lines joined by `sep`.
    pub fn text(&self, sep: &str) -> String {
        self.lines.join(sep)
    }

    /// (row, column), columns in characters.
    pub fn cursor(&self) -> (usize, usize) {
        (self.row, self.col)
    }

    pub fn is_empty(&self) -> bool {
        self.lines.iter().all(|l| l.is_empty())
    }

    pub fn apply(&mut self, edit: Edit) {
        let len = width(&self.lines[self.row]);
        match edit {
            Edit::Char(c) => {
                let at = byte_at(&self.lines[self.row], self.col);
                self.lines[self.row].insert(at, c);
                self.col += 1;
            }
            Edit::Newline => {
                let at = byte_at(&self.lines[self.row], self.col);
                let rest = self.lines[self.row].split_off(at);
                self.row += 1;
                self.lines.insert(self.row, rest);
                self.col = 0;
            }
            Edit::Backspace if self.col > 0 => {
                let at = byte_at(&self.lines[self.row], self.col - 1);
                self.lines[self.row].remove(at);
                self.col -= 1;
            }
            Edit::Backspace if self.row > 0 => {
                let line = self.lines.remove(self.row);
                self.row -= 1;
                self.col = width(&self.lines[self.row]);
                self.lines[self.row].push_str(&line);
            }
            Edit::Delete if self.col < len => {
                let at = byte_at(&self.lines[self.row], self.col);
                self.lines[self.row].remove(at);
            }
            Edit::Delete if self.row + 1 < self.lines.len() => {
                let next = self.lines.remove(self.row + 1);
                self.lines[self.row].push_str(&next);
            }
            Edit::Left if self.col > 0 => self.col -= 1,
            Edit::Left if self.row > 0 => {
                self.row -= 1;
                self.col = width(&self.lines[self.row]);
            }
            Edit::Right if self.col < len => self.col += 1,
            Edit::Right if self.row + 1 < self.lines.len() => {
                self.row += 1;
                self.col = 0;
            }
            Edit::Up if self.row > 0 => {
                self.row -= 1;
                self.col = self.col.min(width(&self.lines[self.row]));
            }
            Edit::Down if self.row + 1 < self.lines.len() => {
                self.row += 1;
                self.col = self.col.min(width(&self.lines[self.row]));
            }
            Edit::Home => self.col = 0,
            Edit::End => self.col = len,
            _ => {}
        }
    }

    /// Type `s` at the cursor.
    pub fn type_str(&mut self, s: &str) {
        for c in s.chars() {
            self.apply(if c == '\n' { Edit::Newline } else { Edit::Char(c) });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typing_moving_and_deleting_across_lines() {
        let mut t = TextField::new("ab\ncd", "");
        assert_eq!(t.cursor(), (0, 0));
        t.apply(Edit::End);
        t.type_str("é!");
        assert_eq!(t.lines(), ["abé!", "cd"]);
        t.apply(Edit::Delete); // joins the next line
        assert_eq!(t.lines(), ["abé!cd"]);
        t.apply(Edit::Backspace);
        t.apply(Edit::Backspace);
        assert_eq!((t.text("\n"), t.cursor()), ("abcd".to_string(), (0, 2)));
        t.apply(Edit::Newline);
        assert_eq!((t.lines().to_vec(), t.cursor()), (vec!["ab".to_string(), "cd".to_string()], (1, 0)));
        t.apply(Edit::Backspace); // back onto the line above
        assert_eq!((t.text("\n"), t.cursor()), ("abcd".to_string(), (0, 2)));
        t.apply(Edit::Left);
        t.apply(Edit::Left);
        t.apply(Edit::Left); // stops at the start
        t.apply(Edit::Backspace);
        assert_eq!((t.text("\n"), t.cursor()), ("abcd".to_string(), (0, 0)));
        let mut t = TextField::new("long line\nx", "");
        t.apply(Edit::End);
        t.apply(Edit::Down);
        assert_eq!(t.cursor(), (1, 1), "the column is clamped to the shorter line");
        t.apply(Edit::Down);
        t.apply(Edit::Right);
        assert_eq!(t.cursor(), (1, 1), "nothing below or after the end");
    }

    #[test]
    fn empty_text_has_one_line() {
        let t = TextField::new("", "why");
        assert!(t.is_empty() && t.lines() == [""]);
        assert_eq!(TextField::default().lines(), [""]);
    }
}
