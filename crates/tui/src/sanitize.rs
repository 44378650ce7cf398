//! Text from models and files is shown with control characters and escape sequences
//! neutralised: nothing a model writes can change the terminal.

/// Replace ESC sequences and other control characters with visible placeholders; keep
/// newlines, turn tabs into spaces.
pub fn sanitize(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\n' => out.push('\n'),
            '\t' => out.push_str("    "),
            '\u{1b}' => {
                out.push('␛');
                // Swallow a CSI/OSC sequence body so it cannot be reassembled.
                if let Some(&next) = chars.peek() {
                    if next == '[' || next == ']' {
                        chars.next();
                        for d in chars.by_ref() {
                            if ('@'..='~').contains(&d) && next == '[' || d == '\u{7}' {
                                break;
                            }
                        }
                    }
                }
            }
            c if c.is_control() => out.push('�'),
            // Bidirectional overrides could reorder what is shown.
            '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}' => out.push('�'),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_controls_are_neutralised() {
        let s = sanitize("ok\u{1b}[2J\u{1b}]0;title\u{7}x\u{0}\r\nnext\tline\u{202e}");
        assert!(!s.chars().any(|c| c.is_control() && c != '\n'), "{s:?}");
        assert!(s.starts_with("ok␛␛x"), "both sequences are shown as one mark each, their bodies dropped: {s:?}");
        assert!(s.contains("\nnext    line"));
        assert_eq!(sanitize("plain text"), "plain text");
    }
}
