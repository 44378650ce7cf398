//! OpenSCENARIO's expressions (`${…}`, ASAM OpenSCENARIO 1.2+, "Expressions"): numbers,
//! `$parameter` references, `pi`, `true`/`false`, the arithmetic operators, comparisons,
//! `not`/`and`/`or`, and the standard's functions (`round floor ceil sqrt pow sin cos tan
//! asin acos atan sign abs max min`).
//!
//! Written here rather than taken from an expression crate: the grammar is the standard's
//! own (`$` before a name, `and`/`or`/`not` as words, `%`), a division by zero must be an
//! error that names the expression rather than an infinity, and the whole is some 200 lines.

/// What an expression or a parameter holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Number(f64),
    Bool(bool),
    Text(String),
}

impl Value {
    /// The number it holds; a text that reads as a number is one (a parameter's value as
    /// the file writes it), a boolean is not.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Number(x) => Some(*x),
            // "inf" and "nan" parse as floats; neither is a parameter's number.
            Value::Text(t) => t.trim().parse::<f64>().ok().filter(|x| x.is_finite()),
            Value::Bool(_) => None,
        }
    }

    /// As the file would write it: `25`, `13.8889`, `true`, the text itself.
    pub fn text(&self) -> String {
        match self {
            Value::Number(x) if x.fract() == 0.0 && x.abs() < 1e15 => format!("{}", *x as i64),
            Value::Number(x) => format!("{x}"),
            Value::Bool(b) => b.to_string(),
            Value::Text(t) => t.clone(),
        }
    }
}

/// Why an expression does not evaluate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExprError {
    #[error("`{expr}`: {message}")]
    Syntax { expr: String, message: String },
    #[error("`{expr}`: no parameter `{name}` is declared")]
    Undeclared { expr: String, name: String },
    #[error("`{expr}`: divides by zero")]
    DivisionByZero { expr: String },
    #[error("`{expr}`: {message}")]
    Domain { expr: String, message: String },
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Num(f64),
    Param(String),
    Word(String),
    Op(&'static str),
    Open,
    Close,
    Comma,
}

impl Token {
    /// As the expression writes it.
    fn shown(&self) -> String {
        match self {
            Token::Num(x) => format!("`{x}`"),
            Token::Param(p) => format!("`${p}`"),
            Token::Word(w) => format!("`{w}`"),
            Token::Op(o) => format!("`{o}`"),
            Token::Open => "`(`".into(),
            Token::Close => "`)`".into(),
            Token::Comma => "`,`".into(),
        }
    }
}

fn tokens(src: &str, expr: &str) -> Result<Vec<Token>, ExprError> {
    let syntax = |message: String| ExprError::Syntax { expr: expr.to_string(), message };
    // Characters are counted in the text the errors quote (`${` included).
    let base = expr.find(src).map_or(0, |b| expr[..b].chars().count());
    let chars: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let name_at = |mut j: usize| {
            let start = j;
            while j < chars.len() && (chars[j].is_alphanumeric() || chars[j] == '_') {
                j += 1;
            }
            (chars[start..j].iter().collect::<String>(), j)
        };
        match c {
            ' ' | '\t' | '\n' | '\r' => i += 1,
            '(' => (out.push(Token::Open), i += 1).1,
            ')' => (out.push(Token::Close), i += 1).1,
            ',' => (out.push(Token::Comma), i += 1).1,
            '$' => {
                let (name, j) = name_at(i + 1);
                if name.is_empty() {
                    return Err(syntax(format!("a `$` with no parameter name at character {}", base + i + 1)));
                }
                out.push(Token::Param(name));
                i = j;
            }
            '0'..='9' | '.' => {
                let start = i;
                while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                    i += 1;
                }
                if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                    let mut j = i + 1;
                    if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                        j += 1;
                    }
                    if j < chars.len() && chars[j].is_ascii_digit() {
                        i = j;
                        while i < chars.len() && chars[i].is_ascii_digit() {
                            i += 1;
                        }
                    }
                }
                let text: String = chars[start..i].iter().collect();
                out.push(Token::Num(text.parse().map_err(|_| syntax(format!("`{text}` is not a number")))?));
            }
            c if c.is_alphabetic() || c == '_' => {
                let (name, j) = name_at(i);
                out.push(Token::Word(name));
                i = j;
            }
            _ => {
                let two: String = chars[i..(i + 2).min(chars.len())].iter().collect();
                let op = ["<=", ">=", "==", "!="].into_iter().find(|o| *o == two);
                if let Some(op) = op {
                    out.push(Token::Op(op));
                    i += 2;
                } else if let Some(op) = ["+", "-", "*", "/", "%", "<", ">"].into_iter().find(|o| o.starts_with(c)) {
                    out.push(Token::Op(op));
                    i += 1;
                } else {
                    return Err(syntax(format!("unexpected `{c}` at character {}", base + i + 1)));
                }
            }
        }
    }
    Ok(out)
}

/// Evaluates one expression against the parameters `lookup` knows.
struct Eval<'a> {
    tokens: Vec<Token>,
    at: usize,
    expr: &'a str,
    lookup: &'a dyn Fn(&str) -> Option<Value>,
}

impl Eval<'_> {
    fn syntax(&self, message: impl Into<String>) -> ExprError {
        ExprError::Syntax { expr: self.expr.to_string(), message: message.into() }
    }
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.at)
    }
    fn word(&self, w: &str) -> bool {
        matches!(self.peek(), Some(Token::Word(x)) if x == w)
    }
    fn op(&self, ops: &[&str]) -> Option<&'static str> {
        match self.peek() {
            Some(Token::Op(o)) if ops.contains(o) => Some(o),
            _ => None,
        }
    }
    fn num(&self, v: Value, what: &str) -> Result<f64, ExprError> {
        v.number().ok_or_else(|| self.syntax(format!("{what} wants a number, not `{}`", v.text())))
    }
    /// A result, unless it overflowed.
    fn finite(&self, x: f64) -> Result<Value, ExprError> {
        if x.is_finite() {
            Ok(Value::Number(x))
        } else {
            Err(ExprError::Domain { expr: self.expr.to_string(), message: "a result too large for a number".into() })
        }
    }
    fn truth(&self, v: Value) -> Result<bool, ExprError> {
        match v {
            Value::Bool(b) => Ok(b),
            Value::Text(t) if t == "true" || t == "false" => Ok(t == "true"),
            other => Err(self.syntax(format!("`{}` is not true or false", other.text()))),
        }
    }

    fn or(&mut self) -> Result<Value, ExprError> {
        let mut v = self.and()?;
        while self.word("or") {
            self.at += 1;
            let (a, b) = (self.truth(v)?, self.and()?);
            v = Value::Bool(self.truth(b)? || a);
        }
        Ok(v)
    }
    fn and(&mut self) -> Result<Value, ExprError> {
        let mut v = self.not()?;
        while self.word("and") {
            self.at += 1;
            let (a, b) = (self.truth(v)?, self.not()?);
            v = Value::Bool(self.truth(b)? && a);
        }
        Ok(v)
    }
    fn not(&mut self) -> Result<Value, ExprError> {
        if self.word("not") {
            self.at += 1;
            let v = self.not()?;
            return Ok(Value::Bool(!self.truth(v)?));
        }
        self.comparison()
    }
    fn comparison(&mut self) -> Result<Value, ExprError> {
        let a = self.sum()?;
        let Some(op) = self.op(&["<", "<=", ">", ">=", "==", "!="]) else { return Ok(a) };
        self.at += 1;
        let b = self.sum()?;
        let (x, y) = (self.num(a, op)?, self.num(b, op)?);
        Ok(Value::Bool(match op {
            "<" => x < y,
            "<=" => x <= y,
            ">" => x > y,
            ">=" => x >= y,
            "==" => x == y,
            _ => x != y,
        }))
    }
    fn sum(&mut self) -> Result<Value, ExprError> {
        let mut v = self.product()?;
        while let Some(op) = self.op(&["+", "-"]) {
            self.at += 1;
            let (a, b) = (self.num(v, op)?, self.product()?);
            let b = self.num(b, op)?;
            v = self.finite(if op == "+" { a + b } else { a - b })?;
        }
        Ok(v)
    }
    fn product(&mut self) -> Result<Value, ExprError> {
        let mut v = self.unary()?;
        while let Some(op) = self.op(&["*", "/", "%"]) {
            self.at += 1;
            let (a, b) = (self.num(v, op)?, self.unary()?);
            let b = self.num(b, op)?;
            if op != "*" && b == 0.0 {
                return Err(ExprError::DivisionByZero { expr: self.expr.to_string() });
            }
            v = self.finite(match op {
                "*" => a * b,
                "/" => a / b,
                _ => a % b,
            })?;
        }
        Ok(v)
    }
    fn unary(&mut self) -> Result<Value, ExprError> {
        if self.op(&["-"]).is_some() {
            self.at += 1;
            let v = self.unary()?;
            return Ok(Value::Number(-self.num(v, "-")?));
        }
        self.primary()
    }
    fn primary(&mut self) -> Result<Value, ExprError> {
        let Some(t) = self.peek().cloned() else { return Err(self.syntax("ends where a value is wanted")) };
        self.at += 1;
        match t {
            Token::Num(x) => Ok(Value::Number(x)),
            Token::Param(name) => (self.lookup)(&name).ok_or(ExprError::Undeclared { expr: self.expr.to_string(), name }),
            Token::Open => {
                let v = self.or()?;
                match self.peek() {
                    Some(Token::Close) => {
                        self.at += 1;
                        Ok(v)
                    }
                    _ => Err(self.syntax("a `(` is not closed")),
                }
            }
            Token::Word(w) if w == "pi" => Ok(Value::Number(std::f64::consts::PI)),
            Token::Word(w) if w == "true" || w == "false" => Ok(Value::Bool(w == "true")),
            Token::Word(w) => self.call(&w),
            other => Err(self.syntax(format!("unexpected {}", other.shown()))),
        }
    }
    fn call(&mut self, name: &str) -> Result<Value, ExprError> {
        if self.peek() != Some(&Token::Open) {
            return Err(self.syntax(format!("`{name}` is neither a function nor a `$` parameter")));
        }
        self.at += 1;
        let mut args = Vec::new();
        if self.peek() != Some(&Token::Close) {
            loop {
                let v = self.or()?;
                args.push(self.num(v, name)?);
                match self.peek() {
                    Some(Token::Comma) => self.at += 1,
                    Some(Token::Close) => break,
                    _ => return Err(self.syntax(format!("`{name}(` is not closed"))),
                }
            }
        }
        self.at += 1;
        let v = apply(name, &args).map_err(|e| match e {
            Misuse::Arity(n) => self.syntax(format!("{name} takes {n} argument{}, not {}", if n == 1 { "" } else { "s" }, args.len())),
            Misuse::Domain(what) => ExprError::Domain { expr: self.expr.to_string(), message: what.to_string() },
            Misuse::Unknown => self.syntax(format!("no function `{name}`")),
        })?;
        Ok(Value::Number(v))
    }
}

/// Why a function does not apply to its arguments.
enum Misuse {
    /// It takes this many.
    Arity(usize),
    Domain(&'static str),
    Unknown,
}

/// The standard's function `name` of `args`.
fn apply(name: &str, args: &[f64]) -> Result<f64, Misuse> {
    let want = |n: usize| if args.len() == n { Ok(()) } else { Err(Misuse::Arity(n)) };
    let domain = |ok: bool, what: &'static str| if ok { Ok(()) } else { Err(Misuse::Domain(what)) };
    let x = args.first().copied().unwrap_or(0.0);
    let v = match name {
        "round" | "floor" | "ceil" | "sqrt" | "sin" | "cos" | "tan" | "asin" | "acos" | "atan" | "sign" | "abs" => {
            want(1)?;
            match name {
                "round" => x.round(),
                "floor" => x.floor(),
                "ceil" => x.ceil(),
                "sqrt" => {
                    domain(x >= 0.0, "the square root of a negative number")?;
                    x.sqrt()
                }
                "sin" => x.sin(),
                "cos" => x.cos(),
                "tan" => x.tan(),
                "asin" | "acos" => {
                    domain((-1.0..=1.0).contains(&x), "an arc sine or cosine outside [-1, 1]")?;
                    if name == "asin" {
                        x.asin()
                    } else {
                        x.acos()
                    }
                }
                "atan" => x.atan(),
                "sign" => {
                    if x > 0.0 {
                        1.0
                    } else if x < 0.0 {
                        -1.0
                    } else {
                        0.0
                    }
                }
                _ => x.abs(),
            }
        }
        "pow" | "max" | "min" => {
            want(2)?;
            let y = args[1];
            match name {
                "pow" => {
                    domain(!(x == 0.0 && y < 0.0), "zero to a negative power")?;
                    x.powf(y)
                }
                "max" => x.max(y),
                _ => x.min(y),
            }
        }
        _ => return Err(Misuse::Unknown),
    };
    domain(v.is_finite(), "a result that is not a finite number")?;
    Ok(v)
}

/// The value of `text` as an attribute holds it: `${expression}`, `$parameter`, or the
/// literal text itself.
pub fn attribute(text: &str, lookup: &dyn Fn(&str) -> Option<Value>) -> Result<Value, ExprError> {
    let t = text.trim();
    if let Some(inner) = t.strip_prefix("${") {
        let Some(inner) = inner.strip_suffix('}') else {
            return Err(ExprError::Syntax { expr: t.to_string(), message: "a `${` with no closing `}`".into() });
        };
        return evaluate(inner, t, lookup);
    }
    if let Some(name) = t.strip_prefix('$') {
        return lookup(name).ok_or(ExprError::Undeclared { expr: t.to_string(), name: name.to_string() });
    }
    Ok(Value::Text(text.to_string()))
}

/// Evaluate the inside of `${…}`; `shown` is how errors quote it.
pub fn evaluate(src: &str, shown: &str, lookup: &dyn Fn(&str) -> Option<Value>) -> Result<Value, ExprError> {
    let mut e = Eval { tokens: tokens(src, shown)?, at: 0, expr: shown, lookup };
    let v = e.or()?;
    if e.at < e.tokens.len() {
        return Err(e.syntax(format!("unexpected {} after a whole expression", e.tokens[e.at].shown())));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(name: &str) -> Option<Value> {
        match name {
            "Ego_speed_kph" => Some(Value::Text("50".into())),
            "Ego_width" => Some(Value::Number(1.815)),
            "Overlap" => Some(Value::Number(25.0)),
            "zero" => Some(Value::Number(0.0)),
            _ => None,
        }
    }

    fn eval(s: &str) -> Result<Value, ExprError> {
        attribute(s, &params)
    }

    #[test]
    fn the_suite_s_expressions_evaluate() {
        let n = |s: &str| eval(s).unwrap().number().unwrap();
        assert!((n("${$Ego_speed_kph/3.6}") - 13.888_888).abs() < 1e-5);
        assert!((n("${$Ego_width*($Overlap/100)-$Ego_width/2}") - (-0.45375)).abs() < 1e-12);
        assert!((n("${0.6/2-0.36}") - (-0.06)).abs() < 1e-12);
        assert_eq!(n("${-$Overlap}"), -25.0);
        assert_eq!(n("${1*pi/2}"), std::f64::consts::FRAC_PI_2);
        assert_eq!(n("${pow(2, 10) + sqrt(16) - abs(-1)}"), 1027.0);
        assert_eq!(n("${2 + 3 * 4 - 10 % 4}"), 12.0);
        assert_eq!(n("${-2 * -3}"), 6.0);
        assert!((n("${atan(1) * 4}") - std::f64::consts::PI).abs() < 1e-12);
        assert!((n("${sin(pi/2) + cos(0)}") - 2.0).abs() < 1e-12);
        assert_eq!(n("${1.5e1}"), 15.0);
        assert_eq!(n("$Overlap"), 25.0);
        assert_eq!(eval("${$Overlap > 20 and not ($Overlap == 30)}").unwrap(), Value::Bool(true));
        assert_eq!(eval("plain").unwrap(), Value::Text("plain".into()));
    }

    #[test]
    fn bad_expressions_say_what_is_wrong() {
        assert!(matches!(eval("${1/$zero}"), Err(ExprError::DivisionByZero { .. })));
        assert!(matches!(eval("${5 % 0}"), Err(ExprError::DivisionByZero { .. })));
        let e = eval("${$Nope*2}").unwrap_err();
        assert_eq!(e, ExprError::Undeclared { expr: "${$Nope*2}".into(), name: "Nope".into() });
        assert!(matches!(eval("$Nope"), Err(ExprError::Undeclared { .. })));
        for bad in ["${(1+2}", "${1 +}", "${pow(2)}", "${foo(1)}", "${1 2}", "${1 # 2}", "${$}", "${2"] {
            assert!(matches!(eval(bad), Err(ExprError::Syntax { .. })), "{bad}: {:?}", eval(bad));
        }
        assert!(matches!(eval("${sqrt(-1)}"), Err(ExprError::Domain { .. })));
        assert!(eval("${1/$zero}").unwrap_err().to_string().contains("divides by zero"));
        assert!(matches!(eval("${1e308*10}"), Err(ExprError::Domain { .. })));
        assert!(eval("${1 # 2}").unwrap_err().to_string().contains("unexpected `#` at character 5"), "{}", eval("${1 # 2}").unwrap_err());
        assert!(eval("${1 2}").unwrap_err().to_string().contains("unexpected `2` after a whole expression"));
        assert_eq!(Value::Text("inf".into()).number(), None);
    }
}
